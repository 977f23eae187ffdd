"""Re-evaluate a finished ``hriml-train task=pose3d`` run in place with the current association code.

    hriml-bench pose3d-reevaluate outputs/train/pose3d_default                 # its checkpoints/best.ckpt
    hriml-bench pose3d-reevaluate outputs/train/pose3d_default --ckpt last.ckpt

It reads the run's ``config.yaml`` and ``metrics.json`` and rewrites its tables, figures and metrics through
:func:`hriml.training.pose3d_module.report_pose3d`.
"""

from __future__ import annotations

import argparse
import json
import logging
from pathlib import Path

from omegaconf import OmegaConf

from hriml.training.pose3d_module import report_pose3d

__all__ = ["main"]


def main(argv=None) -> int:
    """``hriml-bench pose3d-reevaluate <run> [--ckpt best.ckpt]``: re-evaluate a finished
    ``task=pose3d`` run (its ``config.yaml``) with the current association code; rewrites its tables."""
    ap = argparse.ArgumentParser(prog="hriml-bench pose3d-reevaluate", description=main.__doc__)
    ap.add_argument("run", type=Path, help="a hriml-train task=pose3d run folder")
    ap.add_argument("--ckpt", type=Path, default=None, help="default: <run>/checkpoints/best.ckpt")
    a = ap.parse_args(argv)
    cfg_path = a.run / "config.yaml"
    if not cfg_path.is_file():
        ap.error(f"{a.run}: no config.yaml (expected a hriml-train task=pose3d run folder)")
    cfg = OmegaConf.load(cfg_path)
    if (cfg.get("task") or {}).get("name") != "pose3d":
        ap.error(f"{cfg_path}: not a task=pose3d run")
    logging.basicConfig(level=logging.INFO, format="[%(asctime)s][%(name)s][%(levelname)s] - %(message)s")
    tc = OmegaConf.to_container(cfg.pose3d, resolve=True)
    old = json.loads((a.run / "metrics.json").read_text()) if (a.run / "metrics.json").is_file() else {}
    extra = {k: old[k] for k in ("seed", "n_params", "fit_seconds", "steps", "mlflow_run_id") if k in old}
    report_pose3d(a.ckpt or a.run / "checkpoints" / "best.ckpt", a.run, {**tc["data"], "seed": int(cfg.seed)},
                  tc["evaluate"], extra)
    return 0
