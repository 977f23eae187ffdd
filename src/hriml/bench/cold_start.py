"""``hriml-bench cold-start``: how long a fresh process takes to load an exported forecaster and make its first
forecast (the robot's start-up), and how long ``hriml-train --help`` / ``hriml-export --help`` take.

Each figure is the median of ``--repeats`` fresh processes, measured side by side in one run:

- ``python``: an interpreter that imports nothing (the floor every process pays);
- ``import``: ``from hriml.runtime import load_predictor`` inside the process;
- ``load``: ``load_predictor(<model>.onnx, threads=1)`` (ONNX Runtime session, metadata checks);
- ``first_predict``: its first forecast of one window;
- ``process``: the whole process, wall clock, as the robot's launcher sees it;
- ``hriml-train --help``, ``hriml-export --help``: the whole command, wall clock.

The model is ``--model <file>.onnx``, or the seed's chosen forecaster (``model=seq2seq_t2v64`` at its configured
size, fresh weights: the time does not depend on the weights) exported to a temporary folder. Targets (issue 16):
``load`` under 0.5 s cold, each ``--help`` under 1 s. Writes ``cold_start.{csv,md}`` (default
``experiments/runtime/``).
"""

from __future__ import annotations

import argparse
import json
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import pandas as pd
import torch
from hydra import compose, initialize_config_module
from omegaconf import OmegaConf

from hriml.machine import cpu_model
from hriml.runtime.export import export_onnx, parity_poses
from hriml.tables import write_table
from hriml.training.forecast_module import ForecastModule

__all__ = ["cold_start", "main"]

_PROBE = r"""
import sys, time, json
t0 = time.perf_counter()
import numpy as np
from hriml.runtime import load_predictor
t1 = time.perf_counter()
p = load_predictor(sys.argv[1], threads=1)
t2 = time.perf_counter()
p.predict(np.load(sys.argv[2]))
t3 = time.perf_counter()
print(json.dumps({"import": t1 - t0, "load": t2 - t1, "first_predict": t3 - t2,
                  "heavy": sorted(m for m in ("torch", "lightning", "hydra", "mlflow") if m in sys.modules)}))
"""


def _chosen_forecaster(folder: Path) -> Path:
    """The seed's chosen forecaster (``model=seq2seq_t2v64``, its configured size) with fresh weights, exported."""
    with initialize_config_module("hriml.conf", version_base="1.3"):
        cfg = compose("train", overrides=["model=seq2seq_t2v64"])
    torch.manual_seed(0)
    module = ForecastModule(net=OmegaConf.to_container(cfg.model.net, resolve=True), layout=cfg.data.layout,
                            t_in=round(cfg.data.past_s * cfg.data.fps), t_out=round(cfg.data.future_s * cfg.data.fps),
                            fps=cfg.data.fps, canonicalize=cfg.model.canonicalize, name=cfg.model.name)
    ckpt = folder / "run" / "checkpoints" / "best.ckpt"
    ckpt.parent.mkdir(parents=True)
    torch.save({"state_dict": module.state_dict(), "hyper_parameters": dict(module.hparams)}, ckpt)
    return export_onnx(ckpt, log_to_mlflow=False).path


def _wall(cmd: list[str]) -> float:
    t0 = time.perf_counter()
    subprocess.run(cmd, check=True, capture_output=True)
    return time.perf_counter() - t0


def _probe(model: Path, window: Path) -> dict:
    t0 = time.perf_counter()
    out = subprocess.run([sys.executable, "-c", _PROBE, str(model), str(window)], check=True, capture_output=True,
                         text=True)
    row = json.loads(out.stdout.strip().splitlines()[-1])
    row["process"] = time.perf_counter() - t0
    return row


def cold_start(model: Path | None = None, repeats: int = 7) -> pd.DataFrame:
    """One row per measured figure: median, min and max seconds over ``repeats`` fresh processes."""
    with tempfile.TemporaryDirectory() as d:
        path = Path(model) if model is not None else _chosen_forecaster(Path(d))
        meta = load_meta(path)
        window = Path(d) / "window.npy"
        np.save(window, parity_poses(meta["layout"], meta["fps"], 1, meta["t_in"], seed=0)[0])
        rows = {k: [] for k in ("python", "import", "load", "first_predict", "process", "hriml-train --help",
                                "hriml-export --help")}
        for _ in range(int(repeats)):
            rows["python"].append(_wall([sys.executable, "-c", "pass"]))
            probe = _probe(path, window)
            if probe["heavy"]:
                raise RuntimeError(f"cold start imported {probe['heavy']}: the runtime is not light any more")
            for k in ("import", "load", "first_predict", "process"):
                rows[k].append(probe[k])
            for cli in ("hriml-train", "hriml-export"):
                rows[f"{cli} --help"].append(_wall([shutil.which(cli) or cli, "--help"]))
    return pd.DataFrame([{"figure": k, "median_s": float(np.median(v)), "min_s": float(np.min(v)),
                          "max_s": float(np.max(v)), "repeats": len(v)} for k, v in rows.items()])


def load_meta(path: Path) -> dict:
    """``layout``, ``fps``, ``t_in`` of an exported forecaster (from its metadata, without a torch import)."""
    from hriml.runtime import load_predictor  # the runtime itself: only its metadata is read here

    p = load_predictor(path, threads=1)
    return {"layout": p.layout, "fps": p.fps, "t_in": p.t_in}


def main(argv=None) -> int:
    """``hriml-bench cold-start``: run :func:`cold_start`, write ``cold_start.{csv,md}`` and print it."""
    ap = argparse.ArgumentParser(prog="hriml-bench cold-start", description=__doc__.split("\n\n")[0])
    ap.add_argument("--model", type=Path, default=None, help="an exported forecaster (.onnx); default: the chosen one")
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--out", type=Path, default=Path("experiments/runtime"))
    args = ap.parse_args(argv)
    df = cold_start(args.model, args.repeats)
    targets = {"load": 0.5, "hriml-train --help": 1.0, "hriml-export --help": 1.0}
    df["target_s"] = [targets.get(f, float("nan")) for f in df["figure"]]
    notes = [f"Regenerate: `hriml-bench cold-start --repeats {args.repeats}`"
             + (f" --model {args.model}" if args.model else "") + f"; {cpu_model()}, one ORT thread",
             "each figure: fresh processes; `load` = load_predictor(<model>.onnx) after the runtime's import"]
    write_table(df, args.out, "cold_start", "Cold start of the runtime and the command lines", notes, floatfmt=".3f")
    print((args.out / "cold_start.md").read_text())
    return 0
