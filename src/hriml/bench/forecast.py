"""Run-time benchmark of the forecasters: eager PyTorch vs ONNX Runtime, side by side in one run.

For every Table 1 row and horizon (330 / 720 / 1000 ms -> 5 / 11 / 15 decoder steps at 15 FPS) it measures
- latency at batch 1 (p50 / p90 / p99 over ``calls`` calls after ``warmup``) through the same
  :class:`~hriml.runtime.predictor.Predictor` API the robot uses, for eager PyTorch and ONNX Runtime, each with
  intra-op threads 1 and the library's default;
- the raw ``InferenceSession.run`` latency at batch 1 (no input checks), and the graph's node count, which
  bounds a small recurrent model at batch 1 (per-operator overhead, not arithmetic);
- throughput at batch 64 (windows per second);
- the speed-up ORT / PyTorch (eager p50 over ORT p50, same thread count).
Weights do not change run time, so by default every row is built from its config with fresh weights; pass
trained checkpoints (``--sweep``) to time those instead. Results: CSV + markdown + a bar chart.

    hriml-bench forecast                                   # all rows, fresh weights, -> experiments/runtime/
    hriml-bench forecast --sweep multirun/<table1 sweep>   # the trained seed-0 checkpoints instead
    hriml-bench forecast --rows seq2seq_t2v64 --calls 2000
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import shlex
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import pandas as pd
import torch
from omegaconf import OmegaConf

from hriml.data.datamodule import ForecastDataModule
from hriml.files import atomic_write_text
from hriml.machine import cpu_model
from hriml.runtime.export import export_onnx
from hriml.runtime.predictor import TorchPredictor, load_predictor
from hriml.tables import new_figure, save_figure
from hriml.training.checkpoint import load_checkpoint
from hriml.training.forecast_module import ForecastModule
from hriml.training.metrics import HORIZONS_MS, horizon_frame

ROWS = ("seq2seq_base", "seq2seq_rc", "seq2seq_rc_bi", "seq2seq_am_rc_bi", "seq2seq_t2v32", "seq2seq_t2v64",
        "seq2seq_t2v128", "seq2seq_beam", "simlpe")


def latencies_ms(fn, x, calls: int, warmup: int) -> np.ndarray:
    for _ in range(warmup):
        fn(x)
    out = np.empty(calls)
    for i in range(calls):
        t0 = time.perf_counter()
        fn(x)
        out[i] = (time.perf_counter() - t0) * 1000.0
    return out


def throughput(fn, x, seconds: float = 1.0) -> float:
    """Windows per second at the batch size of ``x``."""
    fn(x)
    n, t0 = 0, time.perf_counter()
    while time.perf_counter() - t0 < seconds:
        fn(x)
        n += 1
    return n * x.shape[0] / (time.perf_counter() - t0)


def realistic_past(n: int, t_in: int, layout: str, seed: int = 0) -> np.ndarray:
    """``n`` windows of synthetic motion (the embedded generator), ``(n, t_in, J, 3)`` float32."""
    dm = ForecastDataModule(layout=layout, past_s=t_in / 15.0, synthetic=dict(
        n_subjects=3, sequences_per_subject=1, duration_s=30.0, val_subjects=["S02"], test_subjects=["S03"]))
    ds = dm.dataset("test")
    idx = np.random.default_rng(seed).choice(len(ds), size=n, replace=len(ds) < n)
    return np.stack([ds[int(i)][0].numpy() for i in idx])


def write_tables(df: pd.DataFrame, out: Path, meta: dict) -> None:
    out.mkdir(parents=True, exist_ok=True)
    atomic_write_text(out / "latency.csv", df.to_csv(index=False))
    atomic_write_text(out / "environment.json", json.dumps(meta, indent=2))
    show = df.copy()
    for c in show.columns:
        if show[c].dtype.kind == "f":
            show[c] = show[c].map(lambda v: f"{v:.4g}")
    md = ["# Forecaster run time: eager PyTorch vs ONNX Runtime", "",
          f"Regenerate: `{meta['command']}`", "",
          f"- machine: {meta['cpu']} ({meta['cores']} cores); torch {meta['torch']}, "
          f"onnxruntime {meta['onnxruntime']}, "
          f"onnx {meta['onnx']}; {meta['calls']} calls after {meta['warmup']} warm-up calls per figure.",
          "- latency: one forecast at batch 1 through `Predictor.predict` (input checks included), ms; "
          "`ort_raw`: the bare `InferenceSession.run`; throughput: windows/s at batch 64.",
          "- speed-up = eager PyTorch p50 / ORT p50 at the same thread count.", "",
          show.to_markdown(index=False), "", "![latency](latency.png)", ""]
    atomic_write_text(out / "latency.md", "\n".join(md))


def plot(df: pd.DataFrame, path: Path, horizon_ms: int = 1000) -> None:
    """Bar chart of the p50 latencies at batch 1 of every row at ``horizon_ms``, written atomically."""
    d = df[df["horizon_ms"] == horizon_ms]
    cols = [c for c in ("torch_t1_p50_ms", "torch_tdef_p50_ms", "ort_t1_p50_ms", "ort_tdef_p50_ms") if c in d]
    x = np.arange(len(d))
    w = 0.8 / len(cols)
    fig = new_figure((10, 4.5))
    ax = fig.subplots()
    for i, c in enumerate(cols):
        label = c.replace("_p50_ms", "").replace("tdef", "default threads").replace("t1", "1 thread")
        ax.bar(x + (i - (len(cols) - 1) / 2) * w, d[c], w, label=label)
    ax.set_xticks(x, d["model"], rotation=25, ha="right", fontsize=8)
    ax.set_ylabel(f"p50 latency at batch 1, {horizon_ms} ms horizon (ms)")
    ax.set_yscale("log")
    ax.legend(fontsize=8)
    ax.set_title("eager PyTorch vs ONNX Runtime")
    fig.tight_layout()
    save_figure(fig, path, dpi=100)


def _row_checkpoint(model: str, t_out: int, folder: Path, sweep: Path | None) -> Path:
    """A checkpoint of Table 1 row ``model`` decoding ``t_out`` steps: trained weights from ``sweep`` (its
    seed-0 job) when given, else fresh weights from the row's config (run time does not depend on weights)."""
    from hydra import compose, initialize_config_module  # hydra: only for rows built from their config

    if sweep is not None:
        found = sorted(sweep.glob(f"*_{model}_s0/checkpoints/best.ckpt")) or sorted(
            sweep.glob(f"*_{model}_s*/checkpoints/best.ckpt"))
        if not found:
            raise FileNotFoundError(f"--sweep {sweep}: no checkpoint of {model}")
        ckpt = load_checkpoint(found[0])
        hp, state = dict(ckpt["hyper_parameters"]), ckpt["state_dict"]
    else:
        with initialize_config_module("hriml.conf", version_base="1.3"):
            cfg = compose("train", overrides=[f"model={model}"])
        torch.manual_seed(0)
        hp = dict(net=OmegaConf.to_container(cfg.model.net, resolve=True), layout=cfg.data.layout,
                  t_in=int(round(cfg.data.past_s * cfg.data.fps)), t_out=t_out, fps=float(cfg.data.fps),
                  canonicalize=cfg.model.canonicalize, scale=(0.25, 0.25, 0.25), name=model)
        hp = dict(ForecastModule(**hp).hparams)  # with the defaults (kind, lr, ...) a checkpoint carries
        torch.manual_seed(0)
        state = ForecastModule(**hp).state_dict()
    hp["t_out"] = t_out
    path = folder / f"{model}_{t_out}.ckpt"
    torch.save({"state_dict": state, "hyper_parameters": hp}, path)
    return path


def bench_forecast(rows=ROWS, horizons_ms=HORIZONS_MS, calls: int = 1000, warmup: int = 100, batch: int = 64,
                   sweep: Path | None = None, progress=print) -> pd.DataFrame:
    """Measure every row x horizon; returns one DataFrame row each (see the module docstring)."""
    default_threads = torch.get_num_threads()
    records = []
    with tempfile.TemporaryDirectory(prefix="hriml-bench-") as tmp:
        tmp = Path(tmp)
        for model in rows:
            for ms in horizons_ms:
                k = horizon_frame(ms, 15.0)
                ckpt = _row_checkpoint(model, k, tmp, sweep)
                t0 = time.perf_counter()
                report = export_onnx(ckpt, tmp / f"{model}_{k}.onnx", log_to_mlflow=False)
                export_s = time.perf_counter() - t0
                tp = TorchPredictor.from_checkpoint(ckpt)
                x1 = realistic_past(1, tp.t_in, tp.layout)
                xb = realistic_past(batch, tp.t_in, tp.layout, seed=1)
                rec = {"model": model, "horizon_ms": ms, "steps": k, "params": tp.n_params,
                       "onnx_nodes": report.nodes["forecaster"], "onnx_nodes_ort": report.nodes_ort["forecaster"],
                       "export_parity_s": export_s, "parity_max_abs_m": report.max_error}
                for label, threads in (("t1", 1), ("tdef", default_threads)):
                    torch.set_num_threads(threads)
                    lt = latencies_ms(tp.predict, x1, calls, warmup)
                    op = load_predictor(report.path, threads=1 if label == "t1" else None)
                    lo = latencies_ms(op.predict, x1, calls, warmup)
                    for name, arr in (("torch", lt), ("ort", lo)):
                        for q in (50, 90, 99):
                            rec[f"{name}_{label}_p{q}_ms"] = float(np.percentile(arr, q))
                    rec[f"speedup_{label}"] = rec[f"torch_{label}_p50_ms"] / rec[f"ort_{label}_p50_ms"]
                    rec[f"torch_{label}_b{batch}_per_s"] = throughput(tp.predict, xb)
                    rec[f"ort_{label}_b{batch}_per_s"] = throughput(op.predict, xb)
                    if label == "t1":
                        xr = np.ascontiguousarray(x1[:, -op.t_in:], dtype=np.float32)
                        rec["ort_raw_t1_p50_ms"] = float(np.percentile(latencies_ms(op.raw, xr, calls, warmup), 50))
                torch.set_num_threads(default_threads)
                records.append(rec)
                progress(f"{model:18s} {ms:5d} ms: torch {rec['torch_t1_p50_ms']:.3f} ms, "
                         f"ORT {rec['ort_t1_p50_ms']:.3f} ms (1 thread, p50), speed-up {rec['speedup_t1']:.1f}x, "
                         f"{rec['onnx_nodes']} nodes")
    return pd.DataFrame(records)


def environment(command: str, calls: int, warmup: int) -> dict:
    """The machine and library versions of a run, for ``environment.json``."""
    import onnx  # versions only: the rest of the bench reaches it through the exporter
    import onnxruntime  # versions only, as onnx

    return {"command": command, "cpu": cpu_model(), "cores": os.cpu_count(), "torch": torch.__version__,
            "onnxruntime": onnxruntime.__version__, "onnx": onnx.__version__, "calls": calls, "warmup": warmup,
            "torch_default_threads": torch.get_num_threads(), "platform": platform.platform()}


def _parser() -> argparse.ArgumentParser:
    fc = argparse.ArgumentParser(prog="hriml-bench forecast",
                                 description="forecaster latency: eager PyTorch vs ONNX Runtime")
    fc.add_argument("--rows", nargs="+", default=list(ROWS), choices=list(ROWS))
    fc.add_argument("--horizons", nargs="+", type=int, default=[330, 720, 1000])
    fc.add_argument("--calls", type=int, default=1000, help="timed calls per figure (after warm-up)")
    fc.add_argument("--warmup", type=int, default=100)
    fc.add_argument("--sweep", type=Path, default=None, help="a table1_ablation multirun folder (trained weights)")
    fc.add_argument("--out", type=Path, default=Path("experiments/runtime"))
    return fc


def main(argv: list[str] | None = None) -> int:
    """``hriml-bench forecast``: time every row x horizon, write ``latency.{csv,md,png}`` and
    ``environment.json`` into ``--out`` and print the markdown table."""
    argv = list(sys.argv[2:] if argv is None else argv)
    ap = _parser()
    args = ap.parse_args(argv)
    command = "hriml-bench forecast" + "".join(" " + shlex.quote(a) for a in argv)
    if args.calls < 1 or args.warmup < 0:
        ap.error("--calls must be >= 1 and --warmup >= 0")
    if args.sweep is not None and not args.sweep.is_dir():
        print(f"hriml-bench: error: --sweep {args.sweep} is not a folder", file=sys.stderr)
        return 2
    meta = environment(command, args.calls, args.warmup)
    try:
        df = bench_forecast(args.rows, args.horizons, args.calls, args.warmup, sweep=args.sweep,
                            progress=lambda s: print(s, flush=True))
    except (FileNotFoundError, ValueError) as e:
        print(f"hriml-bench: error: {e}", file=sys.stderr)
        return 2
    write_tables(df, args.out, meta)
    plot(df, args.out / "latency.png", horizon_ms=max(args.horizons))
    print((args.out / "latency.md").read_text())
    return 0
