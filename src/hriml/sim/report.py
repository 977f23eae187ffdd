"""Tables and figures of the replayed scenarios, in the layout of the seed's Tables 2-4 and Fig. 5.

- :func:`rmse_table`: Table 2 — RMSE per direction (X, Y, Z, overall by Eq. 12) per speed and predictor,
  mean and SD over the repetitions, and the improvement over the reference row ("pose prediction: no",
  the zero-velocity baseline) in percent, ``100 (ref - value) / ref``.
- :func:`reaction_table`: Tables 3 and 4 — reaction time from the start of the hand's motion per plane and
  predictor, its improvement (same formula: a shorter time is better), the true hand's crossing time, the
  robot's delay after it (negative: before it) and its mean magnitude, how many repetitions reacted at all,
  and zone events before the hand moved (false alarms). The seed's improvement rewards any earlier trigger;
  ``abs_delay_s`` is the figure that also penalises reacting too early.
- :func:`timing_table`: per predictor, the per-step time of each stage (sensing per frame, prediction and
  control per tick) and the real-time factor (simulated seconds per wall-clock second).
- :func:`plot_hand_following` (Fig. 5: trajectories per axis, error distributions) and :func:`plot_reactions`.

Hand-written: pandas/matplotlib formatting of this project's results.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from hriml.tables import new_figure, save_figure

__all__ = ["records_frame", "rmse_table", "reaction_table", "timing_table", "plot_hand_following", "plot_reactions",
           "predictor_colours"]

PALETTE = ["tab:blue", "tab:purple", "tab:orange", "tab:brown", "tab:olive", "tab:cyan"]  # predictors, in order

_DIRECTIONS = (("X", "rmse_x"), ("Y", "rmse_y"), ("Z", "rmse_z"), ("Overall", "rmse"))


def records_frame(records) -> pd.DataFrame:
    return pd.DataFrame([r.row() for r in records])


def _order(df: pd.DataFrame, reference: str) -> list[str]:
    names = list(dict.fromkeys(df["predictor"]))
    return [reference] + [n for n in names if n != reference] if reference in names else names


def _improvement(value: float, ref: float) -> float:
    return float("nan") if not np.isfinite(ref) or ref == 0 else 100.0 * (ref - value) / ref


def rmse_table(df: pd.DataFrame, reference: str = "zero_velocity") -> pd.DataFrame:
    rows = []
    variants = list(dict.fromkeys(df["variant"]))
    for direction, key in _DIRECTIONS:
        for v in variants:
            sub = df[df["variant"] == v]
            ref = sub.loc[sub["predictor"] == reference, key].mean() if reference in set(sub["predictor"]) else np.nan
            for p in _order(sub, reference):
                vals = sub.loc[sub["predictor"] == p, key]
                rows.append({"direction": direction, "speed": v, "predictor": p,
                             "rmse_m": vals.mean(), "sd_m": vals.std(ddof=1) if len(vals) > 1 else 0.0,
                             "improvement_pct": np.nan if p == reference else _improvement(vals.mean(), ref),
                             "n": len(vals)})
    return pd.DataFrame(rows)


def reaction_table(df: pd.DataFrame, reference: str = "zero_velocity") -> pd.DataFrame:
    rows = []
    for v in dict.fromkeys(df["variant"]):
        sub = df[df["variant"] == v]
        ref_rows = sub[sub["predictor"] == reference]
        ref = ref_rows["reaction_time"].mean() if len(ref_rows) else np.nan
        for p in _order(sub, reference):
            s = sub[sub["predictor"] == p]
            rt = s["reaction_time"]
            rows.append({"space": v, "predictor": p, "reaction_time_s": rt.mean(),
                         "sd_s": rt.std(ddof=1) if rt.notna().sum() > 1 else 0.0,
                         "improvement_pct": np.nan if p == reference else _improvement(rt.mean(), ref),
                         "true_time_s": s["true_time"].mean(), "delay_s": s["delay"].mean(),
                         "abs_delay_s": s["delay"].abs().mean(),
                         "reacted": f"{int(s['reacted'].sum())}/{len(s)}",
                         "early_events": int(s["early_events"].sum())})
    return pd.DataFrame(rows)


def timing_table(df: pd.DataFrame) -> pd.DataFrame:
    rows = []
    for p in dict.fromkeys(df["predictor"]):
        s = df[df["predictor"] == p]
        sim, wall = s["sim_s"].sum(), s["wall_s"].sum()
        frames, ticks = s["n_frames"].sum(), s["n_ticks"].sum()
        rows.append({
            "predictor": p, "runs": len(s), "simulated_s": sim,
            "truth_us_per_tick": 1e6 * s["truth_s"].sum() / ticks,
            "sensing_us_per_frame": 1e6 * s["sensing_s"].sum() / frames,
            "prediction_us_per_tick": 1e6 * s["prediction_s"].sum() / ticks,
            "control_us_per_tick": 1e6 * s["control_s"].sum() / ticks,
            "wall_s_per_sim_min": 60.0 * wall / sim, "real_time_factor": sim / wall,
            "fallback_tick_pct": 100.0 * s["n_fallback_ticks"].sum() / ticks,
            "held_tick_pct": 100.0 * s["n_held_ticks"].sum() / ticks,
        })  # fmt: skip
    return pd.DataFrame(rows)


def predictor_colours(names, reference: str) -> dict[str, str]:
    """The colour of each predictor in the replay's figures: the reference red, the others in order from
    :data:`PALETTE`."""
    colours = {reference: "tab:red"}
    for i, p in enumerate(dict.fromkeys(n for n in names if n != reference)):
        colours[p] = PALETTE[i % len(PALETTE)]
    return colours


def plot_hand_following(records, path: Path, variant: str, reference: str = "zero_velocity",
                        window_s: float = 12.0) -> Path:
    """Fig. 5: top, the hand (green) and the end effector of every predictor along X, Y (depth) and Z over the
    first ``window_s`` s of motion; below, the distribution of the tracking error over all traced runs."""
    traced = [r for r in records if r.variant == variant and r.trace is not None]
    if not traced:
        raise ValueError(f"plot_hand_following: no traced run of variant {variant!r}")
    colours = predictor_colours([r.predictor for r in traced], reference)
    fig = new_figure((10, 10))
    grid = fig.add_gridspec(4, 1, height_ratios=[1, 1, 1, 1.4], hspace=0.5)
    first = traced[0].trace
    t = first["t"]
    sel = (t >= first["t_move"]) & (t <= first["t_move"] + window_s)
    axes = [fig.add_subplot(grid[k]) for k in range(3)]
    for k, (ax, name) in enumerate(zip(axes, ("X", "Y (depth)", "Z"))):
        ax.plot(t[sel], first["hand"][sel, k], color="tab:green", lw=2.4, label="hand (true)")
        for r in traced:
            if r.rep == traced[0].rep:
                label = r.predictor + (" (no prediction)" if r.predictor == reference else "")
                ax.plot(t[sel], r.trace["ee"][sel, k], color=colours.get(r.predictor, "k"), lw=1.1, label=label)
        ax.set_ylabel(f"{name} (m)")
        if k == 0:
            ax.set_title(f"hand following, {variant} speed: hand and end effector, repetition {traced[0].rep}")
            ax.legend(fontsize=7, ncol=3, loc="upper right")
    axes[-1].set_xlabel("time (s)")
    ax2 = fig.add_subplot(grid[3])
    errs: dict[str, list] = {}
    for r in traced:
        tr = r.trace
        m = tr["t"] >= tr["t_move"]
        errs.setdefault(r.predictor, []).append(np.linalg.norm(tr["ee"][m] - tr["hand"][m], axis=1))
    bins = np.linspace(0, max(np.percentile(np.concatenate(v), 99.5) for v in errs.values()), 60)
    for p, v in errs.items():
        ax2.hist(np.concatenate(v), bins=bins, histtype="step", lw=1.6, density=True,
                 color=colours.get(p, "k"), label=p)
    ax2.set_xlabel("tracking error |end effector - hand| (m)")
    ax2.set_ylabel("density")
    n_reps = len({r.rep for r in traced})
    ax2.set_title(f"distribution of the tracking error ({n_reps} repetitions)")
    ax2.legend(fontsize=8)
    return save_figure(fig, path, dpi=110, bbox_inches="tight")


def plot_reactions(table: pd.DataFrame, path: Path, title: str) -> Path:
    """Reaction time per plane and predictor (bars, SD whiskers), the true crossing as a black tick."""
    spaces = list(dict.fromkeys(table["space"]))
    preds = list(dict.fromkeys(table["predictor"]))
    fig = new_figure((8, 4.2))
    ax = fig.subplots()
    w = 0.8 / max(len(preds), 1)
    for j, p in enumerate(preds):
        s = table[table["predictor"] == p].set_index("space").reindex(spaces)
        x = np.arange(len(spaces)) + (j - (len(preds) - 1) / 2) * w
        ax.bar(x, s["reaction_time_s"], w, yerr=s["sd_s"], capsize=3, label=p)
    truth = table.groupby("space", sort=False)["true_time_s"].mean().reindex(spaces)
    ax.scatter(np.arange(len(spaces)), truth, marker="_", s=900, color="k", zorder=5, label="true hand crossing")
    ax.set_xticks(np.arange(len(spaces)), spaces)
    ax.set_ylabel("reaction time after the hand starts moving (s)")
    ax.set_title(title)
    ax.axhline(0.0, color="0.6", lw=0.8)
    ax.legend(fontsize=8, loc="center left", bbox_to_anchor=(1.0, 0.5))
    return save_figure(fig, path, dpi=110, bbox_inches="tight")
