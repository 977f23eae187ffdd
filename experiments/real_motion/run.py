"""Forecasters and baselines on real motion capture (issue 14): world and pose-relative MPJPE per horizon.

    python experiments/real_motion/run.py --cmu ../shared/data/cmu --mocap ../shared/data/mocap \
        [--models simlpe:RECIPE seq2seq_t2v64 ...] [--regimes real synthetic synthetic_to_real] [--seeds 0 1 2] \
        [--steps 3000] [--jobs 2] [--out experiments/real_motion]

Uses ``../shared/data`` (real data; a user points ``--cmu`` at their own CMU copy). For each model (optionally
with a recipe of ``RECIPES``), regime and seed it trains ``hriml-train`` (eight upper-body joints, 15 FPS, 2 s
in, 1 s out; CMU split by subject and trial as ``conf/data/cmu.yaml`` says), then evaluates the best checkpoint
(picked on the validation split of the run's data) on

- ``cmu_test``: the held-out CMU subject 03 of that split, and
- ``mocap``: the five files of ``../shared/data/mocap`` (never trained on, other people and activities),

beside zero-velocity, constant-velocity, a damped velocity (decay fitted on the training split) and a ridge
regression from the last frames (fitted on the training split, its history length and penalty chosen on the
validation split). Writes ``results.csv`` (every run, gathered over invocations) and ``results.md`` (mean ± std
over seeds) next to this file. Nothing is tuned on a test split.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor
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
LR = {"simlpe": 3e-4}
RIDGE_FRAMES, RIDGE_ALPHAS = (5, 10, 20), (1e-4, 1e-3, 1e-2, 1e-1)  # siMLPe's own learning rate (official code); the Seq2Seq rows keep the seed's 0.005


def data_config(name: str, **over) -> dict:
    with initialize_config_module("hriml.conf", version_base="1.3"):
        cfg = compose("train", overrides=[f"data={name}"])
    d = OmegaConf.to_container(cfg.data, resolve=False)
    d.update(layout=LAYOUT, **over)
    return d


REGIMES = ("real", "synthetic", "synthetic_to_real", "mixed")
# Training recipes for real motion (issue 14), compared on the validation trials by ablation.py; "" = the model's
# own config. Each adds hriml-train overrides; train_phases is dropped for synthetic data (already plentiful).
RECIPES = {
    "": [],
    "novel": ["model.velocity_weight=0.0"],
    "poseroot": ["model.loss=pose_root"],
    "poseroot_mirror": ["model.loss=pose_root", "augment.mirror=true"],
    "poseroot_mirror_phases": ["model.loss=pose_root", "augment.mirror=true", "data.train_phases=8"],
    "mirror_phases": ["augment.mirror=true", "data.train_phases=8"],
    "b64": ["data.batch_size=64"],
    "poseroot_mirror_phases_b64": ["model.loss=pose_root", "augment.mirror=true", "data.train_phases=8",
                                   "data.batch_size=64"],
    "poseroot_mirror_phases_b64_lr1e3": ["model.loss=pose_root", "augment.mirror=true", "data.train_phases=8",
                                         "data.batch_size=64", "optim.lr=0.001"],
    "poseroot_mirror_phases_b64_lr3e3": ["model.loss=pose_root", "augment.mirror=true", "data.train_phases=8",
                                         "data.batch_size=64", "optim.lr=0.003"],
    "poseroot_mirror_phases_b64_lr1e2": ["model.loss=pose_root", "augment.mirror=true", "data.train_phases=8",
                                         "data.batch_size=64", "optim.lr=0.01"],
    "wide_b64": ["model.net.hidden_dim=128", "data.batch_size=64"],
    # siMLPe as a correction of the ridge forecast (model.net.linear_history: ridge-fitted before training)
    "ridgeres_poseroot_mirror_phases_b64_lr1e2": ["model.net.linear_history=10", "model.loss=pose_root",
                                                  "augment.mirror=true", "data.train_phases=8",
                                                  "data.batch_size=64", "optim.lr=0.01"],
    "ridgeres_poseroot_mirror_phases_b64_lr1e3": ["model.net.linear_history=10", "model.loss=pose_root",
                                                  "augment.mirror=true", "data.train_phases=8",
                                                  "data.batch_size=64", "optim.lr=0.001"],
}


def _data_args(regime: str, cmu: Path) -> list[str]:
    if regime == "synthetic":
        return ["data=synthetic"]
    if regime == "mixed":
        return ["data=mixed", f"data.root={cmu}", "data.real_share=0.5"]
    return ["data=cmu", f"data.root={cmu}"]


def train(model: str, seed: int, steps: int, cmu: Path, out: Path, regime: str = "real", recipe: str = "",
          only_finished: bool = False) -> Path | None:
    """The best checkpoint of ``model`` trained in ``regime`` with the overrides of ``RECIPES[recipe]`` (trained
    once: a finished run whose ``.hydra/overrides.yaml``, written by Hydra, holds the same overrides is reused).
    ``synthetic_to_real``: the synthetic run's best checkpoint (same recipe) fine-tuned on CMU for half the steps.
    ``only_finished``: train nothing; ``None`` where the run has not finished."""
    run = RUNS / f"{model}{'_' + recipe if recipe else ''}_{regime}_s{seed}"
    args = [*_data_args(regime, cmu), f"data.layout={LAYOUT}", f"model={model}", f"seed={seed}",
            f"trainer.max_steps={steps // 2 if regime == 'synthetic_to_real' else steps}",
            "trainer.val_check_interval=250", "logger=none", "evaluate.figures=false", "threads=1",
            f"hydra.run.dir={run}"]
    if model in LR:
        args.append(f"optim.lr={LR[model]}")
    extra = [a for a in RECIPES[recipe] if regime != "synthetic" or not a.startswith("data.train_phases")]
    keys = {a.split("=", 1)[0] for a in extra}
    args = [a for a in args if a.split("=", 1)[0] not in keys] + extra  # a recipe's value replaces the default
    if regime == "synthetic_to_real":
        args.append(f"init_from={train(model, seed, steps, cmu, out, 'synthetic', recipe, only_finished)}")
    if only_finished and not _finished(run, args):
        return None
    if not _finished(run, args):
        t0 = time.perf_counter()
        done = subprocess.run([sys.executable, "-m", "hriml.apps.train", *args], capture_output=True, text=True)
        if done.returncode != 0:
            raise RuntimeError(f"hriml-train {' '.join(args)} failed:\n{done.stderr[-3000:]}")
        print(f"trained {model} {recipe or '(config)'} ({regime}) seed {seed} in {time.perf_counter() - t0:.0f} s",
              flush=True)
    return Path(json.loads((run / "metrics.json").read_text())["best_checkpoint"])


def _finished(run: Path, args: list[str]) -> bool:
    """A run of exactly these overrides finished (its metrics and best checkpoint are there)."""
    try:
        same = list(OmegaConf.load(run / ".hydra" / "overrides.yaml")) == [a for a in args if not a.startswith("hydra.")]
        return same and Path(json.loads((run / "metrics.json").read_text())["best_checkpoint"]).is_file()
    except (OSError, ValueError, KeyError):
        return False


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
    ap.add_argument("--models", nargs="+", default=["simlpe", "seq2seq_t2v64"],
                    help="model config names, each optionally with a recipe of RECIPES: simlpe:poseroot_mirror")
    ap.add_argument("--seeds", nargs="+", type=int, default=[0, 1, 2])
    ap.add_argument("--steps", type=int, default=3000)
    ap.add_argument("--regimes", nargs="+", default=["real"], choices=REGIMES)
    ap.add_argument("--jobs", type=int, default=1, help="training runs at once (one thread each)")
    ap.add_argument("--out", type=Path, default=HERE)
    ap.add_argument("--fresh", action="store_true", help="drop the rows of earlier invocations from results.csv")
    ap.add_argument("--evaluate-only", action="store_true", help="train nothing: evaluate the finished runs only")
    args = ap.parse_args(argv)
    specs = [_spec(m) for m in args.models]
    cmu_dm = instantiate(data_config("cmu", root=str(args.cmu)), _convert_="all")
    sets = {"cmu_test": cmu_dm.dataset("test"),
            "mocap": instantiate(data_config("bvh", paths=[str(args.mocap)], joint_map="auto"), _convert_="all").dataset("test")}
    fitted = fit_baselines(cmu_dm)
    ckpts = train_all(specs, args)
    rows, first = [], True
    for regime in args.regimes:
        for model, recipe in specs:
            for seed in args.seeds:
                if ckpts[model, recipe, regime, seed] is None:
                    print(f"not finished, left out: {model} {recipe} ({regime}) seed {seed}", flush=True)
                    continue
                fc = load_forecast_module(ckpts[model, recipe, regime, seed]).forecaster
                label = f"{model}{' ' + recipe if recipe else ''} ({regime})"
                for name, ds in sets.items():
                    result = evaluate_forecaster(fc, ds, cmu_dm.fps, others=fitted if first else None)
                    rows += rows_of(result, cmu_dm.fps, name, label, seed)
                first = False
    df = pd.DataFrame(rows).drop_duplicates(subset=["data", "method", "seed"])
    write(df, args)
    return 0


def _spec(text: str) -> tuple[str, str]:
    model, _, recipe = text.partition(":")
    if recipe not in RECIPES:
        raise SystemExit(f"--models {text}: unknown recipe {recipe!r}; known: {sorted(RECIPES)}")
    return model, recipe


def train_all(specs, args) -> dict:
    """Every (model, recipe, regime, seed) run, ``--jobs`` at a time; the synthetic runs first, as the
    synthetic -> real runs start from them."""
    jobs = [(m, r, g, s) for g in args.regimes for m, r in specs for s in args.seeds]
    first = [j for j in jobs if j[2] == "synthetic"] + [(m, r, "synthetic", s) for m, r, g, s in jobs
                                                          if g == "synthetic_to_real" and "synthetic" not in args.regimes]
    out = {}
    with ThreadPoolExecutor(max_workers=max(1, args.jobs)) as pool:  # each job is its own hriml-train process
        for wave in (first, [j for j in jobs if j[2] != "synthetic"]):
            futures = {j: pool.submit(train, j[0], j[3], args.steps, args.cmu, args.out, j[2], j[1], args.evaluate_only)
                       for j in dict.fromkeys(wave)}
            out.update({j: f.result() for j, f in futures.items()})
    return out


def fit_baselines(dm) -> dict:
    """Damped velocity (decay fitted on the training trials) and ridge (fitted on the training trials; its
    history length and penalty chosen on the validation trials by the mean of the world and pose-relative MPJPE
    over the horizon, so it is as strong as its data allow)."""
    train_ds, val_ds = dm.dataset("train"), dm.dataset("val")
    damped = fit_damped_velocity(train_ds)
    best = None
    for n_frames in RIDGE_FRAMES:
        for alpha in RIDGE_ALPHAS:
            fc = fit_ridge(train_ds, LAYOUT, n_frames=n_frames, alpha=alpha)
            ps = evaluate_forecaster(fc, val_ds, dm.fps)["per_step"]
            ps = ps[ps["method"] == "model"]
            score = float((ps["mpjpe_mm"] + ps["rel_mpjpe_mm"]).mean())  # world + pose-relative, every horizon
            if best is None or score < best[0]:
                best = (score, n_frames, alpha, fc)
    print(f"damped velocity: decay {float(damped.decay):.3f} per frame; ridge: last {best[1]} frames, alpha "
          f"{best[2]:g} (best of {len(RIDGE_FRAMES) * len(RIDGE_ALPHAS)} on the validation trials)", flush=True)
    return {"damped_velocity": damped, "ridge": best[3]}


def write(df: pd.DataFrame, args) -> None:
    path = args.out / "results.csv"
    if path.is_file() and not args.fresh:  # rows of earlier invocations stay; a rerun of a row replaces it
        df = pd.concat([pd.read_csv(path), df]).drop_duplicates(subset=["data", "method", "seed"], keep="last")
    atomic_write_text(path, df.to_csv(index=False))
    cols = [f"{p}mpjpe_mm_{ms}" for p in ("", "rel_") for ms in HORIZONS_MS]
    md = ["# Forecasters on real motion capture (CMU)", "",
          "Regenerate: the command in `README.md` beside this file (this table gathers every invocation's rows; "
          "`--fresh` starts it over).", "",
          f"MPJPE (mm), {LAYOUT}, 15 FPS, 2 s in / 1 s out. `mpjpe`: world frame; `rel_mpjpe`: neck-relative (neck "
          "subtracted, left out). Regimes: real (the CMU training trials), synthetic (the generator only), "
          "synthetic_to_real (the synthetic run fine-tuned on CMU for half the steps), mixed (half the training "
          "windows from each); best checkpoint on the validation split of that regime's data; mean ± std over "
          "seeds. A recipe after the model's name: the overrides of `run.RECIPES` (chosen on the validation trials "
          "in `ablation.md`). `cmu_test`: the held-out CMU subject 03; `mocap`: the five test files (other people; "
          "never trained on). Damped velocity and ridge: fitted on the training trials (ridge's history and penalty "
          "chosen on the validation trials).", ""]
    for data, g in df.groupby("data", sort=False):
        agg = g.groupby("method", sort=False)[cols].agg(lambda v: _pm(np.asarray(v, float)))
        seeds = g[g["seed"] >= 0].groupby("method")["seed"].nunique()
        agg.insert(0, "seeds", [str(seeds.get(m, "-")) for m in agg.index])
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
