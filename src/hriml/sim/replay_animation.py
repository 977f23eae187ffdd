"""A replayed repetition that moves: ``hriml-replay ... animate=true`` writes ``animations/<scenario>_<variant>.gif``.

One GIF per variant (speed or plane) of the first traced repetition, every predictor of it at once, in two views
side by side: from above (x, y) and from the front (x, z; z up). Drawn per frame: the person's true skeleton
(grey) at the latest camera capture, the joints the rig sensed in that frame (black crosses), the true hand
(green), and per predictor (the colours of :func:`hriml.sim.report.predictor_colours`) the hand position it
sent to the robot (hollow circle) and the robot's end effector (square, with its path over the last second);
in a danger-zone scenario also the zone around the end effector (its protective distance at rest). Frames
are :data:`FPS` per second of simulated time, from ``PRE_S`` before the hand starts moving to ``WINDOW_S``
after it (or the end of the repetition). The title gives the time from the start of the hand's motion.

It reads what :meth:`hriml.sim.scenarios.Scenario.run` keeps in a traced record: ``t`` (control ticks),
``sensed`` (the rig's :class:`~hriml.sensing.rig.Observation`), ``prediction`` (per tick), ``ee`` (hand
following; the danger zone's end effector is fixed) and ``t_move``. Drawn on a Figure (no pyplot).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from hriml.sim.report import predictor_colours
from hriml.skeleton import get_layout
from hriml.tables import new_figure
from hriml.training.animation import WindowAnimation, bone_segments

__all__ = ["FPS", "repetition_animation", "write_repetition_gifs"]

FPS, PRE_S, WINDOW_S, TRAIL_S = 10.0, 1.0, 12.0, 1.0  # frames per simulated second; seconds shown; the path
VIEWS = (("from above", 0, 1), ("from the front", 0, 2))  # title, horizontal and vertical world axis
FIGSIZE = (9.0, 4.4)  # inches, at the GIF's 80 dpi: 720 x 352 pixels


def _runs(records: list, variant: str, rep: int) -> list:
    runs = [r for r in records if r.variant == variant and r.rep == rep and r.trace is not None]
    if not runs or "sensed" not in runs[0].trace:
        raise ValueError(f"animate: no traced run of variant {variant!r}, repetition {rep} with its sensed frames")
    return runs


def _frame_times(trace: dict, fps: float, pre_s: float, window_s: float) -> np.ndarray:
    t = trace["t"]
    t0, t1 = max(float(t[0]), trace["t_move"] - pre_s), min(float(t[-1]), trace["t_move"] + window_s)
    return t0 + np.arange(max(int(np.floor((t1 - t0) * fps + 1e-9)) + 1, 1)) / fps


def _latest(times: np.ndarray, at: np.ndarray) -> np.ndarray:
    """Index of the latest of ``times`` at or before each of ``at`` (-1: none yet)."""
    return np.searchsorted(times, at, side="right") - 1


def repetition_animation(records: list, scenario, variant: str, rep: int = 0, reference: str = "zero_velocity",
                         fps: float = FPS, pre_s: float = PRE_S, window_s: float = WINDOW_S) -> WindowAnimation:
    """The animation of repetition ``rep`` of ``variant`` (every predictor of it) from ``records`` of
    ``scenario.run``; ``artists`` maps ``person``, ``sensed``, ``hand``, ``prediction:<p>``, ``ee:<p>`` and
    ``path:<p>`` to their line in each view, ``times`` are the frames' simulated times."""
    runs = _runs(records, variant, rep)
    first = runs[0].trace
    obs, times = first["sensed"], _frame_times(first, fps, pre_s, window_s)
    cap, tick = _latest(obs.capture_t, times), np.clip(_latest(first["t"], times), 0, None)
    fixed = getattr(scenario, "end_effector", None)
    ee = {r.predictor: np.asarray(r.trace["ee"]) if "ee" in r.trace
          else np.broadcast_to(np.asarray(fixed, dtype=np.float64), (len(first["t"]), 3)) for r in runs}
    pred = {r.predictor: np.asarray(r.trace["prediction"]) for r in runs}
    fig, axes = _figure(obs.truth[cap[cap >= 0]], list(ee.values()), list(pred.values()))
    colours = predictor_colours(list(ee), reference)
    artists = _artists(axes, colours)
    zone = getattr(scenario, "zone", None)
    if zone is not None and fixed is not None:
        _zone(axes, np.asarray(fixed, dtype=np.float64), zone.protective_distance())
    fig.legend(*axes[0].get_legend_handles_labels(), loc="lower center", ncol=4, fontsize=6, frameon=False)
    fig.subplots_adjust(left=0.07, right=0.98, top=0.86, bottom=0.17, wspace=0.25)
    bones = get_layout(scenario.layout).bones
    head = fig.suptitle("", fontsize=9)
    name = f"{scenario.name} {variant}, repetition {rep}"
    n_trail = max(int(round(TRAIL_S / float(np.median(np.diff(first["t"]))))), 1) if len(first["t"]) > 1 else 1

    def update(k: int) -> list:
        """Draw frame ``k``: the person at its latest capture, then each predictor's hand and end effector."""
        c, i = int(cap[k]), int(tick[k])
        pose = obs.truth[c] if c >= 0 else None
        _put(artists["person"], bone_segments(pose, bones) if pose is not None else None)
        _put(artists["sensed"], obs.joints[c] if c >= 0 else None)
        _put(artists["hand"], pose[scenario.joint][None] if pose is not None else None)
        for p in ee:
            _put(artists[f"prediction:{p}"], pred[p][i][None])
            _put(artists[f"ee:{p}"], ee[p][i][None])
            _put(artists[f"path:{p}"], ee[p][max(i - n_trail, 0): i + 1])
        head.set_text(f"{name}: t = {times[k] - first['t_move']:+.1f} s from the hand's start")
        return [head] + [line for lines in artists.values() for line in lines]

    update(0)
    return WindowAnimation(fig, update, len(times), float(fps), artists, times=times)


def _figure(people: np.ndarray, ees: list, preds: list) -> tuple[Any, list]:
    """The figure and its two views, with limits around everything drawn (same scale on both axes)."""
    pts = np.concatenate([people.reshape(-1, 3), *ees, *preds])
    pts = pts[np.isfinite(pts).all(axis=1)]
    fig = new_figure(FIGSIZE)
    axes = list(fig.subplots(1, 2))
    for ax, (title, h, v) in zip(axes, VIEWS):
        lo, hi = pts[:, [h, v]].min(0), pts[:, [h, v]].max(0)
        mid, half = (lo + hi) / 2, max(float((hi - lo).max()) / 2, 0.2) * 1.1
        ax.set_xlim(mid[0] - half, mid[0] + half)
        ax.set_ylim(mid[1] - half, mid[1] + half)
        ax.set_aspect("equal")
        ax.set_title(title, fontsize=8)
        ax.set_xlabel("xyz"[h] + " (m)", fontsize=7)
        ax.set_ylabel("xyz"[v] + " (m)", fontsize=7)
        ax.tick_params(labelsize=6)
    return fig, axes


def _artists(axes: list, colours: dict) -> dict[str, list]:
    """Every line of the animation, one per view, empty until the first update."""
    styles = {"person": dict(color="0.6", lw=2.0, label="person (true)"),
              "sensed": dict(color="k", marker="x", ls="", ms=4, label="sensed joints"),
              "hand": dict(color="tab:green", marker="o", ls="", ms=7, label="hand (true)")}
    for p, c in colours.items():
        styles[f"prediction:{p}"] = dict(color=c, marker="o", ls="", ms=7, mfc="none", mew=1.5, label=f"{p}: hand sent")
        styles[f"ee:{p}"] = dict(color=c, marker="s", ls="", ms=6, label=f"{p}: end effector")
        styles[f"path:{p}"] = dict(color=c, lw=1.0, alpha=0.6)
    return {name: [ax.plot([], [], **({k: v for k, v in kw.items() if k != "label"} if n else kw))[0]
                   for n, ax in enumerate(axes)] for name, kw in styles.items()}


def _zone(axes: list, centre: np.ndarray, radius: float) -> None:
    from matplotlib.patches import Circle  # figures only: the zone's outline

    for n, (ax, (_, h, v)) in enumerate(zip(axes, VIEWS)):
        ax.add_patch(Circle((centre[h], centre[v]), radius, color="tab:red", alpha=0.12,
                            label=f"danger zone ({radius:.2f} m)" if n == 0 else None))


def _put(lines: list, points: np.ndarray | None) -> None:
    """Points ``(n, 3)`` on a line of each view (its two world axes); ``None`` empties them."""
    for line, (_, h, v) in zip(lines, VIEWS):
        if points is None:
            line.set_data([], [])
        else:
            line.set_data(points[:, h], points[:, v])


def write_repetition_gifs(records: list, scenario, out_dir: str | Path, reference: str = "zero_velocity",
                          rep: int = 0) -> list[Path]:
    """``out_dir/<scenario>_<variant>.gif`` per variant of ``records`` (repetition ``rep``); returns the paths."""
    variants = dict.fromkeys(r.variant for r in records if r.trace is not None)
    return [repetition_animation(records, scenario, v, rep, reference).save(Path(out_dir) /
                                                                         f"{scenario.name}_{v}.gif")
            for v in variants]
