"""Forecasts that move: one evaluation window as a 3D skeleton animation (a GIF), frame by frame.

``hriml-evaluate ... animate=true`` writes ``animations/window_<i>.gif`` per chosen window (``animate_windows``;
default: the first window of each test file or sequence, at most :data:`DEFAULT_WINDOWS`). Two 3D panels side by
side, the same axes limits in both: *truth* (left) and *prediction* (right). Over the past frames both show the
observed skeleton in grey; over the future frames the left one shows the true skeleton (green), the right one
the forecast (blue) and, for a mixture model under beam search, the other beams faint. The title gives the time
from the last observed frame (``t = 0``; the past is negative, the forecast positive).

- :func:`choose_windows`: the windows to draw, ``animate_windows`` checked (integers in range) with one error;
- :func:`window_animation`: a :class:`WindowAnimation` (its figure, its ``update(k)`` and artists) of one window;
- :func:`write_window_gifs`: every chosen window of an evaluation's ``examples`` as a GIF.

Everything is drawn on :class:`matplotlib.figure.Figure` objects (:func:`hriml.tables.new_figure`): no pyplot,
no backend switch. Hand-written: matplotlib's ``FuncAnimation`` and ``PillowWriter`` do the rest.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from hriml.skeleton import get_layout
from hriml.tables import new_figure, save_animation

__all__ = ["DEFAULT_WINDOWS", "WindowAnimation", "bone_segments", "choose_windows", "window_animation",
           "write_window_gifs"]

DEFAULT_WINDOWS = 4  # animate_windows=null: the first window of each sequence, at most this many
PAST, TRUTH, PREDICTION = "0.55", "tab:green", "tab:blue"  # the skeletons' colours
FIGSIZE, DPI = (8.0, 4.0), 80  # inches and dots per inch: a 640 x 320 pixel GIF


# ------------------------------------------------------------------------------------------ which windows
def choose_windows(requested: Any, n_windows: int, sequence_index: np.ndarray | None = None,
                   limit: int = DEFAULT_WINDOWS) -> list[int]:
    """The window indices to animate: ``requested`` (an integer or a list of integers in ``0 .. n_windows - 1``)
    checked and without repeats, or, for ``None``, the first window of each sequence (``sequence_index``: the
    sequence of every window), at most ``limit``. Anything else is one ``ValueError`` naming ``animate_windows``."""
    if n_windows < 1:
        raise ValueError("animate=true: the evaluation has no windows to animate")
    if requested is None:
        seq = np.zeros(n_windows, np.int64) if sequence_index is None else np.asarray(sequence_index)
        return sorted(int(i) for i in np.unique(seq, return_index=True)[1])[:limit]
    items = [requested] if _is_int(requested) else requested
    if isinstance(items, (str, bytes)) or not isinstance(items, Sequence) or not items:
        raise ValueError(f"animate_windows={requested!r}: expected a list of window indices (whole numbers in "
                         f"0..{n_windows - 1}), e.g. animate_windows=[0,5], or null for the first window of each file")
    bad = [w for w in items if not _is_int(w) or not 0 <= int(w) < n_windows]
    if bad:
        raise ValueError(f"animate_windows={list(items)!r}: {bad[0]!r} is not a window index; expected whole numbers "
                         f"in 0..{n_windows - 1} (the evaluation has {n_windows} windows)")
    return list(dict.fromkeys(int(w) for w in items))


def _is_int(x: Any) -> bool:
    return isinstance(x, (int, np.integer)) and not isinstance(x, (bool, np.bool_))


# ------------------------------------------------------------------------------------------ one window
@dataclass
class WindowAnimation:
    """One window's animation: ``update(k)`` draws frame ``k`` (of ``n_frames`` = past + future frames) on
    ``fig`` and returns the artists it changed; :meth:`save` writes the GIF.

    ``artists`` maps ``"truth"``, ``"prediction"`` and ``"beam<b>"`` to ``(joints, bones)`` 3D lines: the joints'
    data after ``update(k)`` are that skeleton's joints on frame ``k`` in layout order (the bones' data are the
    bones' end points, :func:`bone_segments`). ``times``: the frames' times where the frames are not one per
    sample (a replay's), else ``None``.
    """

    fig: Any
    update: Any
    n_frames: int
    fps: float
    artists: dict[str, Any] = field(default_factory=dict)
    times: np.ndarray | None = None

    def save(self, path: str | Path) -> Path:
        """The animation as a GIF at the data's frame rate (atomically, :func:`hriml.tables.save_animation`)."""
        from matplotlib.animation import FuncAnimation  # animations only: not needed to evaluate

        anim = FuncAnimation(self.fig, self.update, frames=self.n_frames, interval=1000.0 / self.fps, blit=False,
                             repeat=False)
        return save_animation(anim, path, fps=self.fps, dpi=DPI)


def window_animation(past: np.ndarray, truth: np.ndarray, prediction: np.ndarray, layout: str, fps: float,
                     beams: np.ndarray | None = None, title: str = "") -> WindowAnimation:
    """An animation of one window: ``past (t_in, J, 3)``, ``truth`` and ``prediction (t_out, J, 3)`` (metres,
    world frame, z up) and optionally ``beams (K, t_out, J, 3)`` (drawn faint), bones from ``layout``'s parents."""
    past, truth, prediction = (np.asarray(a, dtype=np.float64) for a in (past, truth, prediction))
    beams = np.zeros((0, *prediction.shape)) if beams is None else np.asarray(beams, dtype=np.float64)
    _check_shapes(past, truth, prediction, beams, get_layout(layout).n_joints)
    bones = get_layout(layout).bones
    t_in = len(past)
    fig = new_figure(FIGSIZE)
    axes = [fig.add_subplot(1, 2, i + 1, projection="3d") for i in range(2)]
    _limits(axes, np.concatenate([past, truth, prediction, beams.reshape(-1, *past.shape[1:])]))
    for ax, name in zip(axes, ("truth", "prediction")):
        ax.set_title(name, fontsize=9)
    artists = {"truth": _skeleton(axes[0], PAST, 2.0), "prediction": _skeleton(axes[1], PAST, 2.0)}
    for b in range(len(beams)):
        artists[f"beam{b}"] = _skeleton(axes[1], PREDICTION, 1.0, alpha=0.25)
    head = fig.suptitle("", fontsize=9)

    def update(k: int) -> list:
        """Draw frame ``k``: the past (``k < t_in``) in grey in both panels, else truth, forecast and beams."""
        future = k >= t_in
        j = k - t_in
        poses = {"truth": truth[j] if future else past[k], "prediction": prediction[j] if future else past[k]}
        colours = {"truth": TRUTH if future else PAST, "prediction": PREDICTION if future else PAST}
        for b in range(len(beams)):
            poses[f"beam{b}"] = beams[b, j] if future else None
        changed = [head]
        for name, pose in poses.items():
            changed += _draw(artists[name], pose, bones, colours.get(name))
        when = "forecast" if future else "past"
        head.set_text(f"{title}{': ' if title else ''}t = {(k - t_in + 1) / fps:+.2f} s ({when})")
        return changed

    update(0)
    return WindowAnimation(fig, update, t_in + len(truth), float(fps), artists)


def _check_shapes(past, truth, prediction, beams, n_joints: int) -> None:
    if past.ndim != 3 or past.shape[1:] != (n_joints, 3) or len(past) < 1:
        raise ValueError(f"window_animation: past expected (t_in, {n_joints}, 3), got {past.shape}")
    if truth.shape != prediction.shape or truth.shape[1:] != (n_joints, 3) or len(truth) < 1:
        raise ValueError(f"window_animation: truth and prediction expected (t_out, {n_joints}, 3) each, got "
                         f"{truth.shape} and {prediction.shape}")
    if beams.ndim != 4 or beams.shape[1:] != truth.shape:
        raise ValueError(f"window_animation: beams expected (K, {len(truth)}, {n_joints}, 3), got {beams.shape}")


def _limits(axes, poses: np.ndarray) -> None:
    """The same cube around every finite joint of the window in each panel (equal scale on x, y, z)."""
    pts = poses.reshape(-1, 3)
    pts = pts[np.isfinite(pts).all(axis=1)]
    lo, hi = (pts.min(0), pts.max(0)) if len(pts) else (np.zeros(3), np.ones(3))
    mid, half = (lo + hi) / 2, max(float((hi - lo).max()) / 2, 0.1) * 1.05
    for ax in axes:
        ax.set_xlim(mid[0] - half, mid[0] + half)
        ax.set_ylim(mid[1] - half, mid[1] + half)
        ax.set_zlim(mid[2] - half, mid[2] + half)
        ax.set_box_aspect((1, 1, 1))
        ax.set_xlabel("x (m)", fontsize=7)
        ax.set_ylabel("y (m)", fontsize=7)
        ax.set_zlabel("z (m)", fontsize=7)
        ax.locator_params(nbins=4)
        ax.tick_params(labelsize=6)


def _skeleton(ax, colour: str, lw: float, alpha: float = 1.0) -> tuple[Any, Any]:
    """Two empty 3D lines on ``ax``: the joints (markers) and the bones."""
    (joints,) = ax.plot([], [], [], "o", ms=2.5 * lw, color=colour, alpha=alpha)
    (bones,) = ax.plot([], [], [], "-", lw=lw, color=colour, alpha=alpha)
    return joints, bones


def _draw(skeleton: tuple[Any, Any], pose: np.ndarray | None, bones: list[tuple[int, int]], colour) -> list:
    """Put ``pose (J, 3)`` on a skeleton's lines (``None``: hide them); returns the lines."""
    joints, lines = skeleton
    for line in skeleton:
        line.set_visible(pose is not None)
        if colour is not None:
            line.set_color(colour)
    if pose is not None:
        joints.set_data_3d(pose[:, 0], pose[:, 1], pose[:, 2])
        seg = bone_segments(pose, bones)
        lines.set_data_3d(seg[:, 0], seg[:, 1], seg[:, 2])
    return [joints, lines]


def bone_segments(pose: np.ndarray, bones: list[tuple[int, int]]) -> np.ndarray:
    """The bones' end points of ``pose (J, 3)`` with a NaN row after each bone, ``(3 n_bones, 3)``: one line
    draws the whole skeleton (matplotlib breaks a line at NaN)."""
    seg = np.full((3 * len(bones), 3), np.nan)
    for n, (child, parent) in enumerate(bones):
        seg[3 * n], seg[3 * n + 1] = pose[child], pose[parent]
    return seg


# ------------------------------------------------------------------------------------------ an evaluation's windows
def write_window_gifs(examples: dict, windows: list[int], out_dir: str | Path, layout: str, fps: float,
                      beams: np.ndarray | None = None, names: list[str] | None = None,
                      method: str = "model") -> list[Path]:
    """``out_dir/window_<i>.gif`` for every window ``i`` of ``windows``, from an evaluation's ``examples``
    (``past``, ``target`` and ``method``'s forecast of every window, :func:`evaluate_forecaster`). ``beams``:
    ``(len(windows), K, t_out, J, 3)`` or ``None``; ``names``: a title per window."""
    out_dir = Path(out_dir)
    paths = []
    for n, w in enumerate(windows):
        title = names[n] if names else f"window {w}"
        anim = window_animation(examples["past"][w], examples["target"][w], examples[method][w], layout, fps,
                                beams=None if beams is None else beams[n], title=title)
        paths.append(anim.save(out_dir / f"window_{w}.gif"))
    return paths
