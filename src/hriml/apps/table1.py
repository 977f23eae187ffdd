"""``hriml-table1 SWEEP_DIR [...]``: the seed's Table 1 from a ``table1_ablation`` multirun.

Reads every job's ``metrics.json`` under the sweep folder(s), groups the jobs by model, and writes
``results.csv`` and ``results.md`` (plus ``mpjpe_vs_horizon.png``) into ``--out`` (default
``experiments/table1``): per row the parameter count, hidden size, MPJPE in mm and accuracy at 330 / 720 /
1000 ms as mean ± std over seeds, and the CPU inference time per horizon (batch 1, one thread, eager
PyTorch, median and 90th percentile over repeated calls of the seed-0 checkpoint, decoding only as many steps as the
horizon needs). The zero- and constant-velocity baselines are rows of the same table.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import torch

from hriml.bench.forecast import latencies_ms
from hriml.machine import cpu_model as cpu_name
from hriml.tables import new_figure, save_figure
from hriml.training.evaluation import ACCURACY_DEFINITION, atomic_write_text, horizon_note
from hriml.training.metrics import HORIZONS_MS, horizon_frame

ROW_ORDER = ["seq2seq_base", "seq2seq_rc", "seq2seq_rc_bi", "seq2seq_am_rc_bi", "seq2seq_t2v32", "seq2seq_t2v64",
             "seq2seq_t2v128", "seq2seq_beam", "simlpe"]
ROW_TITLES = {
    "seq2seq_base": "Seq2Seq (2 layers)",
    "seq2seq_rc": "RC + Seq2Seq",
    "seq2seq_rc_bi": "RC + Bi-RNN + Seq2Seq",
    "seq2seq_am_rc_bi": "AM + RC + Bi-RNN + Seq2Seq",
    "seq2seq_t2v32": "Time2Vec 32 + AM + RC + Bi-RNN",
    "seq2seq_t2v64": "Time2Vec 64 + AM + RC + Bi-RNN (chosen)",
    "seq2seq_t2v128": "Time2Vec 128 + AM + RC + Bi-RNN",
    "seq2seq_beam": "Time2Vec 64 + AM + RC + Bi-RNN + beam search",
    "simlpe": "siMLPe (Guo et al. 2023: DCT + MLP, non-recurrent baseline)",
    "zero_velocity": "zero-velocity baseline",
    "constant_velocity": "constant-velocity baseline",
}


def diverged_jobs(sweep_dirs: list[Path]) -> list[str]:
    """The job folders of ``sweep_dirs`` whose model diverged (``diverged.json``, objective +inf): never a row."""
    return [str(f.parent) for d in sweep_dirs if d.is_dir() for f in sorted(d.rglob("diverged.json"))]


def collect(sweep_dirs: list[Path]) -> list[dict]:
    jobs = []
    for d in sweep_dirs:
        if not d.is_dir():
            raise FileNotFoundError(f"sweep folder {d} does not exist")
        for f in sorted(d.rglob("metrics.json")):
            m = json.loads(f.read_text())
            if "model" in m and "seed" in m:
                m["_dir"] = str(f.parent)
                jobs.append(m)
    if not jobs:
        raise ValueError(f"no finished jobs (metrics.json with model and seed) under {[str(d) for d in sweep_dirs]}")
    return jobs


def time_per_horizon(ckpt: str, fps: float, repeats: int = 200, warmup: int = 20) -> dict[int, tuple[float, float]]:
    """Median and 90th percentile (ms) of one batch-1 forecast per horizon, eager PyTorch, one thread."""
    from hriml.training.checkpoint import load_forecast_module  # pulls lightning: only when checkpoints are timed

    module = load_forecast_module(ckpt)
    fc, hp = module.forecaster, module.hparams
    past = torch.randn(1, hp.t_in, fc.n_joints, 3) * 0.1
    beam = hp.net.get("beam_width") if hp.net.get("output") == "gmm" else None
    out = {}
    full = fc.net.t_out
    with torch.inference_mode():
        for ms in HORIZONS_MS:
            fc.net.t_out = min(horizon_frame(ms, fps), full)
            fn = (lambda p: fc.beam_search(p, beam_width=beam, top_k=1)) if beam and beam > 1 else fc
            ts = latencies_ms(fn, past, repeats, warmup)
            out[ms] = (float(np.median(ts)), float(np.percentile(ts, 90)))
    fc.net.t_out = full
    return out


def pm(values, fmt="{:.1f}") -> str:
    v = np.asarray(values, dtype=float)
    if len(v) == 1:
        return fmt.format(v[0])
    return f"{fmt.format(v.mean())} ± {fmt.format(v.std(ddof=1))}"


def _hidden(value) -> int:
    """A row's hidden size (0 for a network without one, such as siMLPe)."""
    return 0 if value is None or (isinstance(value, float) and np.isnan(value)) else int(value)


def build_table(jobs: list[dict], repeats: int = 200) -> tuple[pd.DataFrame, pd.DataFrame, float]:
    torch.set_num_threads(1)
    df = pd.DataFrame(jobs)
    fps = float(df["fps"].iloc[0])
    rows, raw = [], []
    order = [m for m in ROW_ORDER if m in set(df["model"])] + sorted(set(df["model"]) - set(ROW_ORDER))
    for model in order:
        g = df[df["model"] == model].sort_values("seed")
        times = time_per_horizon(g["best_checkpoint"].iloc[0], fps, repeats=repeats)
        row = {"row": ROW_TITLES.get(model, model), "model": model, "seeds": len(g),
               "params": int(g["n_params"].iloc[0]),
               "hidden": _hidden(g["hidden_size"].iloc[0] if "hidden_size" in g else None)}
        for ms in HORIZONS_MS:
            row[f"MPJPE {ms} ms (mm)"] = pm(g[f"model/mpjpe_mm_{ms}"])
        for ms in HORIZONS_MS:
            if f"model/rel_mpjpe_mm_{ms}" in g:
                row[f"pose-rel. MPJPE {ms} ms (mm)"] = pm(g[f"model/rel_mpjpe_mm_{ms}"])
        for ms in HORIZONS_MS:
            row[f"acc {ms} ms (%)"] = pm(g[f"model/acc_pct_{ms}"])
        for ms in HORIZONS_MS:
            row[f"CPU time {ms} ms (ms)"] = f"{times[ms][0]:.3f} (p90 {times[ms][1]:.3f})"
        rows.append(row)
        for _, j in g.iterrows():
            r = {"model": model, "seed": j["seed"], "params": j["n_params"], "hidden": _hidden(j.get("hidden_size"))}
            for ms in HORIZONS_MS:
                r[f"mpjpe_mm_{ms}"] = j[f"model/mpjpe_mm_{ms}"]
                r[f"rel_mpjpe_mm_{ms}"] = j.get(f"model/rel_mpjpe_mm_{ms}", float("nan"))
                r[f"acc_pct_{ms}"] = j[f"model/acc_pct_{ms}"]
                r[f"cpu_ms_{ms}"] = times[ms][0]
            raw.append(r)
    first = df.iloc[0]
    for base in ("zero_velocity", "constant_velocity"):
        row = {"row": ROW_TITLES[base], "model": base, "seeds": 1, "params": 0, "hidden": 0}
        for ms in HORIZONS_MS:
            row[f"MPJPE {ms} ms (mm)"] = pm([first[f"{base}/mpjpe_mm_{ms}"]])
        for ms in HORIZONS_MS:
            if f"{base}/rel_mpjpe_mm_{ms}" in first:
                row[f"pose-rel. MPJPE {ms} ms (mm)"] = pm([first[f"{base}/rel_mpjpe_mm_{ms}"]])
        for ms in HORIZONS_MS:
            row[f"acc {ms} ms (%)"] = pm([first[f"{base}/acc_pct_{ms}"]])
        for ms in HORIZONS_MS:
            row[f"CPU time {ms} ms (ms)"] = "-"
        rows.append(row)
        r = {"model": base, "seed": -1, "params": 0, "hidden": 0}
        for ms in HORIZONS_MS:
            r[f"mpjpe_mm_{ms}"] = first[f"{base}/mpjpe_mm_{ms}"]
            r[f"rel_mpjpe_mm_{ms}"] = first.get(f"{base}/rel_mpjpe_mm_{ms}", float("nan"))
            r[f"acc_pct_{ms}"] = first[f"{base}/acc_pct_{ms}"]
        raw.append(r)
    return pd.DataFrame(rows), pd.DataFrame(raw), fps


def plot(raw: pd.DataFrame, path: Path) -> None:
    fig = new_figure((9, 4.5))
    ax = fig.subplots()
    names = list(dict.fromkeys(raw["model"]))
    width = 0.8 / len(HORIZONS_MS)
    for i, ms in enumerate(HORIZONS_MS):
        g = raw.groupby("model", sort=False)[f"mpjpe_mm_{ms}"]
        mean, std = g.mean().reindex(names), g.std().reindex(names).fillna(0)
        ax.bar(np.arange(len(names)) + (i - 1) * width, mean, width, yerr=std, capsize=2, label=f"{ms} ms")
    ax.set_xticks(np.arange(len(names)), [ROW_TITLES.get(n, n) for n in names], rotation=30, ha="right", fontsize=7)
    ax.set_ylabel("MPJPE (mm)")
    ax.set_title("Table 1 ablation on the synthetic test split (mean ± std over seeds)")
    ax.legend()
    fig.tight_layout()
    save_figure(fig, path, dpi=100)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="hriml-table1", description=__doc__.split("\n\n")[0])
    ap.add_argument("sweeps", nargs="+", type=Path,
                    help="multirun folder(s) of hriml-train -m experiment=table1_ablation")
    ap.add_argument("--out", type=Path, default=Path("experiments/table1"))
    ap.add_argument("--repeats", type=int, default=200, help="timed calls per model and horizon")
    args = ap.parse_args(argv)
    try:
        jobs = collect(args.sweeps)
    except (ValueError, FileNotFoundError) as e:
        print(f"hriml-table1: error: {e}", file=sys.stderr)
        return 2
    diverged = diverged_jobs(args.sweeps)
    table, raw, fps = build_table(jobs, repeats=args.repeats)
    args.out.mkdir(parents=True, exist_ok=True)
    atomic_write_text(args.out / "results.csv", table.to_csv(index=False))
    atomic_write_text(args.out / "results_per_seed.csv", raw.to_csv(index=False))
    plot(raw, args.out / "mpjpe_vs_horizon.png")
    radius = float(jobs[0].get("radius_m", 0.1))
    steps = sorted({int(j.get("steps", 0)) for j in jobs})
    md = [
        "# Table 1: the Seq2Seq ablation on the synthetic test split",
        "",
        "Regenerate: `hriml-train -m experiment=table1_ablation` then "
        f"`hriml-table1 {' '.join(map(str, args.sweeps))}`.",
        "",
        f"- {horizon_note(fps)}",
        f"- {ACCURACY_DEFINITION.format(radius_cm=radius * 100)}.",
        "- MPJPE: mean Euclidean joint error in millimetres over all test windows and joints at that horizon, in the "
        "world frame; pose-rel.: relative to the neck (subtracted from every joint, left out of the mean): the pose "
        "alone, as motion-prediction benchmarks report.",
        f"- Mean ± std over seeds ({', '.join(str(s) for s in sorted(set(raw['seed'])) if s >= 0)}); "
        f"training steps per job: {steps}.",
        "- CPU time: one batch-1 forecast of that horizon, eager PyTorch, 1 thread, median (90th percentile) over "
        f"{args.repeats} calls after warm-up, seed-0 checkpoint; {cpu_name()}, torch {torch.__version__}. "
        "ONNX Runtime figures belong to the runtime benchmark.",
        "- Hidden sizes keep the ratios of the paper's 'Number of GRUs' column, scaled by 1/20 for the CPU.",
        *([f"- **{len(diverged)} job(s) diverged** and are not in the table: {', '.join(diverged)}."]
          if diverged else []),
        "",
        table.drop(columns=["model"]).to_markdown(index=False),
        "",
        "![MPJPE vs horizon](mpjpe_vs_horizon.png)",
        "",
    ]
    atomic_write_text(args.out / "results.md", "\n".join(md))
    print("\n".join(md))
    return 0


if __name__ == "__main__":
    sys.exit(main())
