"""Forecasters and baselines on real motion capture (issue 14): world and pose-relative MPJPE per horizon.

    python experiments/real_motion/run.py --cmu ../shared/data/cmu --mocap ../shared/data/mocap \
        [--models simlpe seq2seq_t2v64] [--seeds 0 1 2] [--steps 3000] [--out experiments/real_motion]

Uses ``../shared/data`` (real data; a user points ``--cmu`` at their own CMU copy). For each model and seed it
trains ``hriml-train data=cmu`` (real-only) on the CMU training trials (eight upper-body joints, 15 FPS, 2 s in,
1 s out; split by trial as ``conf/data/cmu.yaml`` says), then evaluates the best checkpoint (picked on the
validation trial) on

- ``cmu_test``: the held-out CMU test trial(s) of that split, and
- ``mocap``: the five files of ``../shared/data/mocap`` (never trained on, other people and activities),

beside zero-velocity, constant-velocity, a damped velocity (decay fitted on the training split) and a ridge
regression from the last 10 frames (fitted on the training split). Writes ``results.csv`` (every run) and
``results.md`` (mean ± std over seeds) next to this file. Nothing is tuned on a test split.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
from hydra import compose, initialize_config_module
from hydra.utils import instantiate
from omegaconf import OmegaConf

from hriml.files import atomic_write_text
from hriml.training.checkpoint import load_forecast_module
from hriml.training.evaluation import evaluate_forecaster, summary_table
from hriml.training.fitted_baselines import fit_damped_velocity, fit_ridge
from hriml.training.metrics import HORIZONS_MS

HERE = Path(__file__).resolve().parent
LAYOUT = "UPPER8"
RUNS = Path("outputs/real_motion").resolve()  # the training runs (ignored by git; a finished run is reused)
LR = {"simlpe": 3e-4}  # siMLPe's own learning rate (official code); the Seq2Seq rows keep the seed's 0.005


def data_config(name: str, **over) -> dict:
    with initialize_config_module("hriml.conf", version_base="1.3"):
        cfg = compose("train", overrides=[f"data={name}"])
    d = OmegaConf.to_container(cfg.data, resolve=False)
    d.update(layout=LAYOUT, **over)
    return d


REGIMES = ("real", "synthetic", "synthetic_to_real", "mixed")


def _data_args(regime: str, cmu: Path) -> list[str]:
    if regime == "synthetic":
        return ["data=synthetic"]
    if regime == "mixed":
        return ["data=mixed", f"data.root={cmu}", "data.real_share=0.5"]
    return ["data=cmu", f"data.root={cmu}"]


def train(model: str, seed: int, steps: int, cmu: Path, out: Path, regime: str = "real") -> Path:
    """The best checkpoint of ``model`` trained in ``regime`` (trained once; a finished run is reused).
    ``synthetic_to_real``: the synthetic run's best checkpoint fine-tuned on CMU for half the steps."""
    run = RUNS / f"{model}_{regime}_s{seed}"
    done = (run / "metrics.json").is_file() and Path(json.loads((run / "metrics.json").read_text())["best_checkpoint"]).is_file()
    if not done:
        args = [*_data_args(regime, cmu), f"data.layout={LAYOUT}", f"model={model}", f"seed={seed}",
                f"trainer.max_steps={steps // 2 if regime == 'synthetic_to_real' else steps}",
                "trainer.val_check_interval=250", "logger=none", "evaluate.figures=false", "threads=1",
                f"hydra.run.dir={run}"]
        if model in LR:
            args.append(f"optim.lr={LR[model]}")
        if regime == "synthetic_to_real":
            args.append(f"init_from={train(model, seed, steps, cmu, out, 'synthetic')}")
        t0 = time.perf_counter()
        subprocess.run([sys.executable, "-m", "hriml.apps.train", *args], check=True, capture_output=True)
        print(f"trained {model} ({regime}) seed {seed} in {time.perf_counter() - t0:.0f} s", flush=True)
    return Path(json.loads((run / "metrics.json").read_text())["best_checkpoint"])


def rows_of(result: dict, fps: float, data: str, model: str, seed: int) -> list[dict]:
    table = summary_table(result["per_step"], fps)
    out = []
    for _, r in table.iterrows():
        name = model if r["method"] == "model" else r["method"]
        out.append({"data": data, "method": name, "seed": seed if r["method"] == "model" else -1,
                    "windows": result["n_windows"], **{k: r[k] for k in table.columns if "mpjpe" in k}})
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--cmu", type=Path, required=True)
    ap.add_argument("--mocap", type=Path, required=True)
    ap.add_argument("--models", nargs="+", default=["simlpe", "seq2seq_t2v64"])
    ap.add_argument("--seeds", nargs="+", type=int, default=[0, 1, 2])
    ap.add_argument("--steps", type=int, default=3000)
    ap.add_argument("--regimes", nargs="+", default=["real"], choices=REGIMES)
    ap.add_argument("--out", type=Path, default=HERE)
    args = ap.parse_args(argv)
    cmu_cfg = data_config("cmu", root=str(args.cmu))
    cmu_dm = instantiate(cmu_cfg, _convert_="all")
    sets = {"cmu_test": cmu_dm.dataset("test"),
            "mocap": instantiate(data_config("bvh", paths=[str(args.mocap)], joint_map="auto"), _convert_="all").dataset("test")}
    train_ds = cmu_dm.dataset("train")
    fitted = {"damped_velocity": fit_damped_velocity(train_ds), "ridge": fit_ridge(train_ds, LAYOUT)}
    print(f"damped velocity: decay {float(fitted['damped_velocity'].decay):.3f} per frame (fitted on the training trials)")
    rows = []
    first = True
    for regime in args.regimes:
        for model in args.models:
            for seed in args.seeds:
                fc = load_forecast_module(train(model, seed, args.steps, args.cmu, args.out, regime)).forecaster
                label = f"{model} ({regime})"
                for name, ds in sets.items():
                    result = evaluate_forecaster(fc, ds, cmu_dm.fps, others=fitted if first else None)
                    rows += rows_of(result, cmu_dm.fps, name, label, seed)
                first = False
    df = pd.DataFrame(rows).drop_duplicates(subset=["data", "method", "seed"])
    write(df, args)
    return 0


def write(df: pd.DataFrame, args) -> None:
    atomic_write_text(args.out / "results.csv", df.to_csv(index=False))
    cols = [f"{p}mpjpe_mm_{ms}" for p in ("", "rel_") for ms in HORIZONS_MS]
    md = ["# Forecasters on real motion capture (CMU)", "",
          f"Regenerate: `python experiments/real_motion/run.py --cmu {args.cmu} --mocap {args.mocap} --models "
          f"{' '.join(args.models)} --seeds {' '.join(map(str, args.seeds))} --steps {args.steps} --regimes "
          f"{' '.join(args.regimes)}`.", "",
          f"MPJPE (mm), {LAYOUT}, 15 FPS, 2 s in / 1 s out. `mpjpe`: world frame; `rel_mpjpe`: neck-relative (neck "
          "subtracted, left out). Regimes: real (the CMU training trials), synthetic (the generator only), "
          "synthetic_to_real (the synthetic run fine-tuned on CMU for half the steps), mixed (half the training "
          "windows from each); best checkpoint on the validation split of that regime's data; mean ± std over seeds. `cmu_test`: the held-out CMU trial; `mocap`: the five "
          "test files (never trained on). Damped velocity and ridge: fitted on the training trials.", ""]
    for data, g in df.groupby("data", sort=False):
        agg = g.groupby("method", sort=False)[cols].agg(lambda v: _pm(np.asarray(v, float)))
        zv = g[g["method"] == "zero_velocity"][cols].iloc[0]
        gain = g.groupby("method", sort=False)[cols].mean().apply(lambda r: 100 * (1 - r / zv), axis=1)
        md += [f"## {data} ({int(g['windows'].iloc[0])} windows)", "", agg.reset_index().to_markdown(index=False), "",
               "Below zero-velocity (%):", "", gain.reset_index().to_markdown(index=False, floatfmt=".1f"), ""]
    atomic_write_text(args.out / "results.md", "\n".join(md))
    print("\n".join(md))


def _pm(v: np.ndarray) -> str:
    return f"{v.mean():.1f}" if len(v) == 1 else f"{v.mean():.1f} ± {v.std(ddof=1):.1f}"


if __name__ == "__main__":
    sys.exit(main())
