"""Evaluate a forecaster and the baselines on windows: per-horizon tables and figures.

One function, :func:`evaluate_forecaster`, is used by ``hriml-train`` (test split after training),
``hriml-evaluate`` (any checkpoint on any data) and the Table 1 aggregation, so their numbers agree.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pandas as pd
import torch

from hriml.data.windows import WindowDataset
from hriml.files import atomic_write_text  # noqa: F401  (re-exported)
from hriml.skeleton import get_layout
from hriml.tables import new_figure, save_figure
from hriml.training.metrics import (
    BASELINES,
    HORIZONS_MS,
    accuracy_per_step,
    horizon_frame,
    mpjpe_per_joint,
    mpjpe_per_step,
    mpjpe_relative_per_step,
    pose_relative,
    reference_joint,
)

__all__ = ["evaluate_forecaster", "summary_table", "atomic_write_text", "write_results", "plot_results"]

RELATIVE_DEFINITION = (
    "rel_mpjpe_mm: pose-relative, the {ref} subtracted from every joint of prediction and truth and left out "
    "of the mean (the pose alone, as motion-prediction benchmarks report)."
)
ACCURACY_DEFINITION = (
    "accuracy = share of predicted joints within {radius_cm:g} cm (Euclidean) of the true joint, "
    "over all test windows and joints, at that horizon"
)


def _predict(fn: Callable[[torch.Tensor], torch.Tensor], ds: WindowDataset, batch_size: int):
    preds, targets, pasts = [], [], []
    loader = torch.utils.data.DataLoader(ds, batch_size=batch_size, shuffle=False)
    with torch.no_grad():
        for past, future in loader:
            preds.append(fn(past))
            targets.append(future)
            pasts.append(past)
    return torch.cat(preds), torch.cat(targets), torch.cat(pasts)


def evaluate_forecaster(
    forecaster: torch.nn.Module,
    ds: WindowDataset,
    fps: float,
    radius: float = 0.10,
    beam_width: int | None = None,
    batch_size: int = 256,
    baselines: bool = True,
    others: dict[str, Callable] | None = None,
) -> dict:
    """Per-step MPJPE (world frame and pose-relative) and accuracy of ``forecaster`` (and the baselines) on
    every window of ``ds``, with a per-joint and a per-sequence breakdown.

    Returns ``{"per_step": DataFrame(method, step, time_ms, mpjpe_mm, rel_mpjpe_mm, acc_pct), "per_joint":
    DataFrame(method, joint, step, time_ms, mpjpe_mm, rel_mpjpe_mm), "per_file": DataFrame(method, file,
    windows, step, time_ms, mpjpe_mm, rel_mpjpe_mm), "reference": <joint name>, "examples": {...}}``;
    ``examples`` holds the past, true and predicted poses of every window for the figures. ``others``: more
    ``name -> callable(past) -> future`` rows (e.g. :mod:`hriml.training.fitted_baselines`).
    """
    forecaster.eval()
    t_out = ds.t_out
    methods: dict[str, Callable] = {}
    net = getattr(forecaster, "net", None)
    if beam_width and beam_width > 1 and getattr(net, "output", "point") == "gmm":
        methods["model"] = lambda p: forecaster.beam_search(p, beam_width=beam_width, top_k=1)[0][:, 0]
    else:
        methods["model"] = forecaster
    if baselines:
        for name, f in BASELINES.items():
            methods[name] = lambda p, f=f: f(p, t_out)
    methods.update(others or {})  # more rows: fitted baselines (damped velocity, ridge), other models
    layout = ds.layout
    rows, joints, files, examples = [], [], [], {}
    for name, fn in methods.items():
        pred, target, past = _predict(fn, ds, batch_size)
        what = f"{name} on {getattr(ds, 'name', None) or 'the evaluation windows'}"
        mp = mpjpe_per_step(pred, target, what).numpy()
        rel = mpjpe_relative_per_step(pred, target, layout, what).numpy()
        acc = accuracy_per_step(pred, target, radius, what).numpy()
        for k in range(t_out):
            rows.append(dict(method=name, step=k + 1, time_ms=1000.0 * (k + 1) / fps, mpjpe_mm=mp[k] * 1000.0,
                             rel_mpjpe_mm=rel[k] * 1000.0, acc_pct=acc[k] * 100.0))
        joints += _per_joint_rows(name, pred, target, layout, fps)
        files += _per_file_rows(name, pred, target, ds, fps)
        examples[name] = pred.numpy()
        examples["target"], examples["past"] = target.numpy(), past.numpy()
    dropped = {k: int(v) for k, v in (getattr(ds, "dropped", None) or {}).items()}
    return {"per_step": pd.DataFrame(rows), "per_joint": pd.DataFrame(joints), "per_file": pd.DataFrame(files),
            "reference": reference_joint(layout)[1], "examples": examples, "n_windows": len(ds), "radius": radius,
            "dropped": dropped, "n_short": int(getattr(ds, "n_short", 0))}


def _per_joint_rows(method: str, pred, target, layout: str, fps: float) -> list[dict]:
    """MPJPE per joint and future frame, world and pose-relative (the reference joint's relative error is 0)."""
    world = mpjpe_per_joint(pred, target).numpy()
    rel = mpjpe_per_joint(pose_relative(pred, layout), pose_relative(target, layout)).numpy()
    names = get_layout(layout).joints
    return [dict(method=method, joint=names[j], step=k + 1, time_ms=1000.0 * (k + 1) / fps,
                 mpjpe_mm=world[k, j] * 1000.0, rel_mpjpe_mm=rel[k, j] * 1000.0)
            for j in range(len(names)) for k in range(world.shape[0])]


def _per_file_rows(method: str, pred, target, ds: WindowDataset, fps: float) -> list[dict]:
    """MPJPE per source sequence (file, or synthetic subject) and future frame, world and pose-relative."""
    seq = ds.sequence_indices()
    rows = []
    for k in np.unique(seq):
        sel = torch.from_numpy(np.flatnonzero(seq == k))
        world = mpjpe_per_step(pred[sel], target[sel]).numpy()
        rel = mpjpe_relative_per_step(pred[sel], target[sel], ds.layout).numpy()
        rows += [dict(method=method, file=ds.source_name(int(k)), windows=len(sel), step=s + 1,
                      time_ms=1000.0 * (s + 1) / fps, mpjpe_mm=world[s] * 1000.0, rel_mpjpe_mm=rel[s] * 1000.0)
                 for s in range(len(world))]
    return rows


def windows_note(result: dict) -> str:
    """``"120 windows."``, or with what the data lacked: ``"120 windows (15 dropped for missing past joints)."``"""
    parts = [f"{n} dropped for {reason}" for reason, n in (result.get("dropped") or {}).items() if n]
    if result.get("n_short"):
        parts.append(f"{result['n_short']} sequence(s) shorter than one window")
    return f"{result['n_windows']} windows" + (f" ({'; '.join(parts)})." if parts else ".")


def summary_table(per_step: pd.DataFrame, fps: float, horizons_ms=HORIZONS_MS) -> pd.DataFrame:
    """One row per method: MPJPE (mm) in the world frame and pose-relative (``rel_``), and accuracy (%), at each
    horizon (frame ``round(ms * fps / 1000)``)."""
    out = []
    for method, g in per_step.groupby("method", sort=False):
        g = g.set_index("step")
        row = {"method": method}
        for col, prefix in (("mpjpe_mm", "mpjpe_mm"), ("rel_mpjpe_mm", "rel_mpjpe_mm")):
            for ms in horizons_ms:
                k = horizon_frame(ms, fps)
                if k in g.index and col in g.columns:
                    row[f"{prefix}_{ms}"] = float(g.loc[k, col])
        for ms in horizons_ms:
            k = horizon_frame(ms, fps)
            if k in g.index:
                row[f"acc_pct_{ms}"] = float(g.loc[k, "acc_pct"])
        row["mpjpe_mm_mean"] = float(g["mpjpe_mm"].mean())
        out.append(row)
    return pd.DataFrame(out)


def horizon_note(fps: float, horizons_ms=HORIZONS_MS) -> str:
    parts = [f"{ms} ms -> future frame {horizon_frame(ms, fps)} ({1000 * horizon_frame(ms, fps) / fps:.0f} ms)"
             for ms in horizons_ms]
    return f"Horizons at {fps:g} FPS: " + "; ".join(parts) + "."


def write_results(result: dict, out_dir: str | Path, fps: float, extra: dict | None = None, title: str = "") -> dict:
    """Write ``metrics.csv`` (per step), ``summary.csv``/``summary.md`` and ``metrics.json`` into ``out_dir``."""
    out_dir = Path(out_dir)
    per_step = result["per_step"]
    summary = summary_table(per_step, fps)
    atomic_write_text(out_dir / "metrics.csv", per_step.to_csv(index=False))
    atomic_write_text(out_dir / "summary.csv", summary.to_csv(index=False))
    relative = RELATIVE_DEFINITION.format(ref=result.get("reference", "neck"))
    md = [f"# {title or 'Forecast evaluation'}", "", windows_note(result), horizon_note(fps),
          "mpjpe_mm: world frame. " + relative, ACCURACY_DEFINITION.format(radius_cm=result["radius"] * 100) + ".",
          "", summary.to_markdown(index=False, floatfmt=".1f"), ""]
    atomic_write_text(out_dir / "summary.md", "\n".join(md))
    _write_breakdowns(result, out_dir, fps, relative)
    metrics = {"n_windows": result["n_windows"], "fps": fps, "radius_m": result["radius"],
               "windows_dropped": result.get("dropped", {}), "sequences_too_short": result.get("n_short", 0),
               **(extra or {})}
    for _, row in summary.iterrows():
        for k, v in row.items():
            if k != "method":
                metrics[f"{row['method']}/{k}"] = v
    atomic_write_text(out_dir / "metrics.json", json.dumps(metrics, indent=2, default=float))
    return metrics


def _at_horizons(df: pd.DataFrame, keys: list[str], fps: float, horizons_ms=HORIZONS_MS) -> pd.DataFrame:
    """``df`` (per step) pivoted to one row per ``keys`` and columns ``<method> <world|rel> <ms>`` (mm)."""
    steps = {horizon_frame(ms, fps): ms for ms in horizons_ms}
    d = df[df["step"].isin(list(steps))].assign(ms=lambda x: x["step"].map(steps))
    wide = d.pivot_table(index=keys, columns=["method", "ms"], values=["mpjpe_mm", "rel_mpjpe_mm"], sort=False)
    wide.columns = [f"{m} {'rel' if v == 'rel_mpjpe_mm' else 'world'} {ms}" for v, m, ms in wide.columns]
    order = sorted(wide.columns, key=lambda c: (list(dict.fromkeys(df["method"])).index(c.split()[0]),
                                                c.split()[1] != "world", int(c.split()[2])))
    return wide[order].reset_index()


def _write_breakdowns(result: dict, out_dir: Path, fps: float, relative: str) -> None:
    """``per_joint.{csv,md}`` always, ``per_file.{csv,md}`` (one row per file or subject) with more than one."""
    for name, keys, title in (("per_joint", ["joint"], "MPJPE per joint"), ("per_file", ["file", "windows"],
                                                                              "MPJPE per file")):
        df = result.get(name)
        if df is None or df.empty or (name == "per_file" and df["file"].nunique() < 2):
            continue
        atomic_write_text(out_dir / f"{name}.csv", df.to_csv(index=False))
        md = [f"# {title} (mm) at {', '.join(f'{ms} ms' for ms in HORIZONS_MS)}", "",
              "world: world frame; " + relative, "",
              _at_horizons(df, keys, fps).to_markdown(index=False, floatfmt=".1f"), ""]
        atomic_write_text(out_dir / f"{name}.md", "\n".join(md))


def plot_results(result: dict, out_dir: str | Path, layout: str, fps: float, joint: str = "r_wrist") -> list[Path]:
    """Figures: true vs predicted wrist trajectories on a few test windows, and error vs horizon."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    ex, per_step = result["examples"], result["per_step"]
    j = get_layout(layout).index(joint)
    past, target = ex["past"], ex["target"]
    # the windows where the wrist moves most over the future second: the interesting ones
    travel = np.linalg.norm(target[:, -1, j] - past[:, -1, j], axis=-1)
    picks = np.argsort(travel)[::-1][: 3]
    t_in, t_out = past.shape[1], target.shape[1]
    tp = (np.arange(t_in) - t_in + 1) / fps
    tf = np.arange(1, t_out + 1) / fps
    fig = new_figure((12, 3 * len(picks)))
    axes = fig.subplots(len(picks), 3, squeeze=False)
    styles = {"model": ("C0", "-"), "zero_velocity": ("C7", ":"), "constant_velocity": ("C2", "--")}
    for r, w in enumerate(picks):
        for c, axis in enumerate("xyz"):
            ax = axes[r, c]
            ax.plot(tp, past[w, :, j, c], "k-", lw=1.5, label="observed")
            ax.plot(tf, target[w, :, j, c], "k--", lw=1.5, label="true future")
            for name, (col, ls) in styles.items():
                if name in ex:
                    ax.plot(tf, ex[name][w, :, j, c], color=col, ls=ls, label=name)
            ax.axvline(0, color="0.8", lw=0.8)
            ax.set_title(f"window {w}: {joint} {axis}")
            ax.set_xlabel("time (s)")
            ax.set_ylabel("m")
    axes[0, 0].legend(fontsize=7)
    fig.tight_layout()
    p1 = save_figure(fig, out_dir / "wrist_trajectories.png", dpi=90)

    fig = new_figure((6, 4))
    ax = fig.subplots()
    for name, g in per_step.groupby("method", sort=False):
        col, ls = styles.get(name, (None, "-"))
        ax.plot(g["time_ms"], g["mpjpe_mm"], marker="o", ms=3, color=col, ls=ls, label=name)
    for ms in HORIZONS_MS:
        ax.axvline(1000 * horizon_frame(ms, fps) / fps, color="0.85", lw=0.8)
    ax.set_xlabel("horizon (ms)")
    ax.set_ylabel("MPJPE (mm)")
    ax.set_title(f"error vs horizon ({result['n_windows']} windows)")
    ax.legend()
    fig.tight_layout()
    p2 = save_figure(fig, out_dir / "error_vs_horizon.png", dpi=90)
    return [p1, p2]
