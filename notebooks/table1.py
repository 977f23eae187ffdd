# ---
# jupyter:
#   jupytext:
#     formats: py:percent
#     text_representation:
#       extension: .py
#       format_name: percent
#   kernelspec:
#     display_name: Python 3
#     language: python
#     name: python3
# ---

# %% [markdown]
# # Table 1: the Seq2Seq ablation
#
# Reads `experiments/table1/` (written by `hriml-table1`) and the MLflow store the sweep logged to, and plots
# error against horizon and parameter count. Open with `jupytext --to notebook notebooks/table1.py` or run
# it as a script. `HRIML_TABLE1_DIR` and `MLFLOW_TRACKING_URI` point it elsewhere (the tests do).

# %%
import os
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import mlflow
import pandas as pd

here = Path.cwd()
root = here.parent if here.name == "notebooks" else here
table_dir = Path(os.environ.get("HRIML_TABLE1_DIR", root / "experiments" / "table1"))
tracking_uri = os.environ.get("MLFLOW_TRACKING_URI", f"sqlite:///{root / 'mlruns' / 'mlflow.db'}")
per_seed = pd.read_csv(table_dir / "results_per_seed.csv")
per_seed.head()

# %% [markdown]
# ## Error against horizon, per row (mean over seeds)

# %%
horizons = [330, 720, 1000]
means = per_seed.groupby("model", sort=False)[[f"mpjpe_mm_{h}" for h in horizons]].mean()
fig, ax = plt.subplots(figsize=(7, 4))
for model, row in means.iterrows():
    ax.plot(horizons, row.values, marker="o", label=model, ls="--" if "velocity" in model else "-")
ax.set_xlabel("horizon (ms)")
ax.set_ylabel("MPJPE (mm)")
ax.legend(fontsize=7)
fig.tight_layout()
fig.savefig(table_dir / "notebook_mpjpe_vs_horizon.png", dpi=80)

# %% [markdown]
# ## Accuracy at 1 s against parameter count

# %%
models = per_seed[per_seed["params"] > 0].groupby("model", sort=False).agg(
    params=("params", "first"), acc=("acc_pct_1000", "mean"), mpjpe=("mpjpe_mm_1000", "mean"))
fig, ax = plt.subplots(figsize=(6, 4))
ax.scatter(models["params"], models["acc"])
for name, r in models.iterrows():
    ax.annotate(name, (r["params"], r["acc"]), fontsize=7)
ax.set_xscale("log")
ax.set_xlabel("parameters")
ax.set_ylabel("accuracy at 1000 ms (%)")
fig.tight_layout()
models

# %% [markdown]
# ## The MLflow runs behind the table

# %%
mlflow.set_tracking_uri(tracking_uri)
runs = mlflow.search_runs(search_all_experiments=True)
cols = [c for c in runs.columns if c.startswith("metrics.test/model/mpjpe_mm")] + ["tags.mlflow.runName", "status"]
runs[[c for c in cols if c in runs.columns]]
