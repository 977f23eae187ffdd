"""Simulation speed: how many times faster than real time one scenario runs on one core.

``hriml-bench replay`` runs the hand-following scenario for ``duration_s`` simulated seconds (default 60) with
each predictor, ``rounds`` times, pinned to one CPU core (``os.sched_setaffinity``) with one intra-op thread,
and writes the per-stage times and the real-time factor (target: at least 100, a minute in 0.6 s, with a
baseline predictor). The rig's one-off calibration is excluded (it runs once per scenario, not per run);
everything a run does is included: the true motion, the sensing, the online prediction and the control.

    hriml-bench replay                                     # simulation speed, baselines, one core
    hriml-bench replay --models outputs/train/<run>/export/seq2seq_t2v64.onnx
"""

from __future__ import annotations

import argparse
import os
import shlex
import sys
import time
from pathlib import Path

import numpy as np
import onnxruntime
import pandas as pd
import torch

from hriml.machine import cpu_model
from hriml.runtime.lineup import build_predictors
from hriml.sim.scenarios import HandFollowing
from hriml.tables import write_table

__all__ = ["bench_replay", "pin_one_core", "write_replay_bench", "main"]


def pin_one_core() -> str:
    """Pin this process to one CPU core where the OS allows it; return a description."""
    if hasattr(os, "sched_setaffinity"):
        core = min(os.sched_getaffinity(0))
        os.sched_setaffinity(0, {core})
        return f"pinned to core {core}"
    return "not pinned (no sched_setaffinity on this OS)"


def bench_replay(predictors: dict, duration_s: float = 60.0, rounds: int = 3, speed: str = "medium",
                 progress=None) -> pd.DataFrame:
    """One row per predictor: the median and best round's stage times and real-time factor."""
    scn = HandFollowing(duration_s=duration_s - 3.0, preroll_s=3.0, repetitions=1, speeds={speed: 0.3 if speed ==
                        "medium" else 0.6})
    rows = []
    for name, p in predictors.items():
        runs = []
        for r in range(rounds + 1):  # the first round warms caches and is dropped
            t0 = time.perf_counter()
            rec = scn.run({name: p}, repetitions=1, trace_reps=0)[0]
            total = time.perf_counter() - t0
            if r:
                runs.append((total, rec.times))
        totals = np.array([t for t, _ in runs])
        best = runs[int(np.argmin(totals))][1]
        d = best.as_dict()
        rows.append({
            "predictor": name, "simulated_s": d["sim_s"], "rounds": rounds,
            "wall_s_median": float(np.median(totals)), "wall_s_best": float(totals.min()),
            "real_time_factor_median": d["sim_s"] / float(np.median(totals)),
            "truth_s": d["truth_s"], "sensing_s": d["sensing_s"], "prediction_s": d["prediction_s"],
            "control_s": d["control_s"], "frames": d["n_frames"], "ticks": d["n_ticks"],
            "prediction_us_per_tick": d["prediction_us_per_tick"], "control_us_per_tick": d["control_us_per_tick"],
        })  # fmt: skip
        if progress:
            progress(f"{name}: {rows[-1]['wall_s_median']:.3f} s for {d['sim_s']:.0f} s simulated "
                     f"({rows[-1]['real_time_factor_median']:.0f}x real time)")
    return pd.DataFrame(rows)


def write_replay_bench(df: pd.DataFrame, out: Path, command: str, pinned: str, threads: int) -> None:
    """``replay_speed.{csv,md}`` in ``out``: the table of :func:`bench_replay` with the machine in its notes."""
    notes = [
        f"command: `{command}`", f"machine: {cpu_model()}, {os.cpu_count()} logical CPUs; {pinned}; "
        f"{threads} intra-op thread; torch {torch.__version__}, onnxruntime {onnxruntime.__version__}",
        "wall = everything one run does except the one-off rig calibration: true motion, sensing, online "
        "prediction, control; median of the rounds after one warm-up round",
        "target: real_time_factor_median >= 100 (60 s simulated in <= 0.6 s) with a baseline predictor",
    ]
    write_table(df, out, "replay_speed", "Simulation speed of the hand-following scenario on one core", notes)


def _parser() -> argparse.ArgumentParser:
    rp = argparse.ArgumentParser(prog="hriml-bench replay",
                                 description="simulation speed of a 60 s hand-following scenario on one core")
    rp.add_argument("--duration", type=float, default=60.0, help="simulated seconds per run")
    rp.add_argument("--rounds", type=int, default=3)
    rp.add_argument("--baselines", nargs="*", default=["zero_velocity", "constant_velocity"])
    rp.add_argument("--models", nargs="*", default=[], help="exported .onnx (or .ckpt) forecasters")
    rp.add_argument("--out", type=Path, default=Path("experiments/replay_speed"))
    return rp


def main(argv: list[str] | None = None) -> int:
    """``hriml-bench replay``: time the scenario with every predictor on one core, write
    ``replay_speed.{csv,md}`` into ``--out`` and print the markdown table."""
    argv = list(sys.argv[2:] if argv is None else argv)
    args = _parser().parse_args(argv)
    command = "hriml-bench replay" + "".join(" " + shlex.quote(a) for a in argv)
    if args.rounds < 1 or args.duration < 5:
        print("hriml-bench: error: --rounds must be >= 1 and --duration >= 5 s", file=sys.stderr)
        return 2
    pinned = pin_one_core()
    torch.set_num_threads(1)
    try:
        predictors = build_predictors(args.models, args.baselines, "UPPER8", 15.0, 1, 3)
        df = bench_replay(predictors, args.duration, args.rounds, progress=lambda s: print(s, flush=True))
    except (FileNotFoundError, ValueError) as e:
        print(f"hriml-bench: error: {e}", file=sys.stderr)
        return 2
    write_replay_bench(df, args.out, command, pinned, 1)
    print((args.out / "replay_speed.md").read_text())
    return 0
