"""Which training recipe for real motion: each recipe of ``run.RECIPES`` scored on the CMU *validation* trials.

    python experiments/real_motion/ablation.py --cmu ../shared/data/cmu [--models simlpe] [--seeds 0 1] \
        [--recipes "" novel poseroot ...] [--regimes real synthetic_to_real] [--steps 3000]

Uses ``../shared/data/cmu`` (real data). Trains like ``run.py`` (runs under ``outputs/real_motion/``, reused by
``run.py``) and evaluates each best checkpoint on the validation split of ``conf/data/cmu.yaml`` (trials 01_13,
01_14) only, so the recipe that ``run.py`` reports on the held-out subject and the mocap files is chosen without
seeing them. Writes ``ablation.csv`` and ``ablation.md`` (mean ± std over seeds) next to this file.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
import pandas as pd
from hydra.utils import instantiate

sys.path.insert(0, str(Path(__file__).resolve().parent))  # run.py beside this file: the same runs and settings

import run  # noqa: E402

from hriml.files import atomic_write_text  # noqa: E402
from hriml.training.checkpoint import load_forecast_module  # noqa: E402
from hriml.training.evaluation import evaluate_forecaster  # noqa: E402
from hriml.training.metrics import HORIZONS_MS  # noqa: E402

COLS = [f"{p}mpjpe_mm_{ms}" for p in ("", "rel_") for ms in HORIZONS_MS]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--cmu", type=Path, required=True)
    ap.add_argument("--models", nargs="+", default=["simlpe"])
    ap.add_argument("--seeds", nargs="+", type=int, default=[0, 1])
    ap.add_argument("--recipes", nargs="+", default=list(run.RECIPES), choices=list(run.RECIPES))
    ap.add_argument("--regimes", nargs="+", default=["real"], choices=run.REGIMES)
    ap.add_argument("--steps", type=int, default=3000)
    ap.add_argument("--out", type=Path, default=run.HERE)
    args = ap.parse_args(argv)
    dm = instantiate(run.data_config("cmu", root=str(args.cmu)), _convert_="all")
    val = dm.dataset("val")
    fitted = run.fit_baselines(dm)  # ridge's settings are chosen on these same trials: its row here is optimistic
    rows = []
    for model in args.models:
        for recipe in args.recipes:
            for regime in args.regimes:
                for seed in args.seeds:
                    ckpt = run.train(model, seed, args.steps, args.cmu, args.out, regime, recipe)
                    res = evaluate_forecaster(load_forecast_module(ckpt).forecaster, val, dm.fps,
                                              others=fitted if not rows else None)
                    new = [{**r, "recipe": recipe or "(config)", "regime": regime}
                           for r in run.rows_of(res, dm.fps, "val", model, seed)]
                    rows += new
                    got = next(r for r in new if r["method"] == model)
                    print(f"{model} {recipe or '(config)'} {regime} seed {seed}: val pose-relative "
                          f"{got['rel_mpjpe_mm_330']:.1f} / {got['rel_mpjpe_mm_1000']:.1f} mm at 330 / 1000 ms", flush=True)
    write(pd.DataFrame(rows), args)
    return 0


def write(df: pd.DataFrame, args) -> None:
    path = args.out / "ablation.csv"
    if path.is_file():  # earlier recipes stay; a rerun of the same (model, recipe, regime, seed) replaces its row
        df = pd.concat([pd.read_csv(path, keep_default_na=False), df]).drop_duplicates(
            subset=["method", "recipe", "regime", "seed"], keep="last")
    atomic_write_text(path, df.to_csv(index=False))
    zv = df[df["method"] == "zero_velocity"][COLS].iloc[0]
    models = df[df["seed"] >= 0]
    key = ["method", "recipe", "regime"]
    agg = models.groupby(key, sort=False)[COLS].agg(lambda v: run._pm(np.asarray(v, float))).reset_index()
    gain = models.groupby(key, sort=False)[COLS].mean().apply(lambda r: 100 * (1 - r / zv), axis=1).reset_index()
    base = df[df["seed"] < 0].drop_duplicates("method")[["method", *COLS]]
    md = ["# Training recipes on the CMU validation trials (01_13, 01_14)", "",
          "Regenerate: `python experiments/real_motion/ablation.py --cmu ../shared/data/cmu` (the recipes of "
          "`run.RECIPES`; add `--regimes real synthetic_to_real`). Only the validation split is used here: "
          "the recipe reported by `run.py` on the held-out subject and the mocap files is chosen from this table.",
          "", "MPJPE (mm), UPPER8, 15 FPS, 2 s in / 1 s out; `rel_`: neck-relative. Mean ± std over seeds.", "",
          agg.to_markdown(index=False), "", "Baselines on the same windows:", "",
          base.to_markdown(index=False, floatfmt=".1f"), "",
          "(ridge: its history length and penalty were chosen on these trials, so its row here is optimistic.)", "",
          "Below zero-velocity (%):", "",
          gain.to_markdown(index=False, floatfmt=".1f"), ""]
    atomic_write_text(args.out / "ablation.md", "\n".join(md))
    print("\n".join(md))


if __name__ == "__main__":
    sys.exit(main())
