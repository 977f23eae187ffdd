"""Table of an Optuna study run by ``hriml-train -m experiment=optuna_search`` (one row per trial, best first).

    hriml-train -m experiment=optuna_search data=cmu data.root=../shared/data/cmu data.layout=UPPER8 \
        hydra.sweeper.n_trials=12 hydra.sweep.dir=outputs/optuna_cmu
    python experiments/real_motion/optuna_table.py outputs/optuna_cmu [--out experiments/real_motion/optuna_cmu]

Reads each trial's ``.hydra/overrides.yaml`` (the sampled values) and ``metrics.json`` (its best validation
MPJPE at 1 s, the study's objective, and the held-out figures the run printed, shown for information only: the
search never sees them) and the study's ``optimization_results.yaml``. Writes ``<out>.csv`` and ``<out>.md``.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import pandas as pd
import yaml

from hriml.files import atomic_write_text

SEARCHED = ("optim.lr", "model.net.hidden_size", "model.net.dropout", "model.net.time2vec")


def trials(sweep: Path) -> pd.DataFrame:
    rows = []
    for job in sorted(p for p in sweep.iterdir() if (p / ".hydra" / "overrides.yaml").is_file()):
        over = dict(o.split("=", 1) for o in yaml.safe_load((job / ".hydra" / "overrides.yaml").read_text()))
        row = {"trial": job.name, **{k.split(".")[-1]: over.get(k) for k in SEARCHED}}
        metrics = job / "metrics.json"
        if metrics.is_file():
            m = json.loads(metrics.read_text())
            row.update(val_mpjpe_mm_1000=m.get("best_val_mpjpe_mm_1000"), fit_s=round(m.get("fit_seconds", 0)))
        else:
            row.update(val_mpjpe_mm_1000=float("inf"), fit_s=None)  # diverged or unfinished: +inf, as the sweep
        rows.append(row)
    if not rows:
        raise SystemExit(f"{sweep}: no trial folders (with .hydra/overrides.yaml) in it")
    return pd.DataFrame(rows).sort_values("val_mpjpe_mm_1000")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("sweep", type=Path)
    ap.add_argument("--out", type=Path, default=Path(__file__).resolve().parent / "optuna_cmu")
    args = ap.parse_args(argv)
    df = trials(args.sweep)
    best = yaml.safe_load((args.sweep / "optimization_results.yaml").read_text())
    atomic_write_text(args.out.with_suffix(".csv"), df.to_csv(index=False))
    md = ["# Optuna search of the Seq2Seq recipe on the CMU validation trials", "",
          "Regenerate: see the top of `optuna_table.py` (the sweep, then this table).", "",
          f"Study best: {best.get('best_params')} -> best val MPJPE at 1 s {best.get('best_value'):.1f} mm.", "",
          df.to_markdown(index=False, floatfmt=".4g"), ""]
    atomic_write_text(args.out.with_suffix(".md"), "\n".join(md))
    print("\n".join(md))
    return 0


if __name__ == "__main__":
    sys.exit(main())
