"""Where the 1 s forecast error comes from: windows by what the wrists do around the present.

usage: python experiments/default_run/predictability.py <best.ckpt> [out folder]

Categories (either wrist, at 15 FPS): ``onset`` = both wrists at rest over the last 0.33 s of the input
(speed < 0.1 m/s) but one travels > 10 cm in the next second: a movement starts that the past does not
announce; ``moving`` = a wrist faster than 0.1 m/s at the present; ``still`` = the rest. Writes
``predictability.csv`` and ``.md`` next to this script.
"""

import sys
from pathlib import Path

import numpy as np
import pandas as pd
import torch

from hriml.data.datamodule import ForecastDataModule
from hriml.skeleton import get_layout
from hriml.training.checkpoint import load_forecast_module
from hriml.training.metrics import zero_velocity

ckpt = sys.argv[1]
out = Path(sys.argv[2]) if len(sys.argv) > 2 else Path(__file__).parent
module = load_forecast_module(ckpt)
hp = module.hparams
dm = ForecastDataModule(fps=hp.fps, past_s=hp.t_in / hp.fps, future_s=hp.t_out / hp.fps, layout=hp.layout)
ds = dm.dataset("test")
past = torch.stack([ds[i][0] for i in range(len(ds))])
fut = torch.stack([ds[i][1] for i in range(len(ds))])
with torch.no_grad():
    pred = module.forecaster(past)
lay = get_layout(hp.layout)
w = [lay.index("r_wrist"), lay.index("l_wrist")]
speed = (past[:, 1:, w] - past[:, :-1, w]).norm(dim=-1) * hp.fps  # (N, T-1, 2)
recent = speed[:, -5:].amax(dim=(1, 2))
travel = (fut[:, :, w] - past[:, -1:, w]).norm(dim=-1).amax(dim=(1, 2))
cat = np.where(recent.numpy() >= 0.1, "moving", np.where(travel.numpy() > 0.10, "onset", "still"))
err_m = (pred - fut).norm(dim=-1)[:, -1].mean(-1).numpy() * 1000
err_z = (zero_velocity(past, hp.t_out) - fut).norm(dim=-1)[:, -1].mean(-1).numpy() * 1000
rows = []
for c in ("still", "moving", "onset", "all"):
    m = np.ones_like(cat, bool) if c == "all" else cat == c
    rows.append({"windows": c, "share_pct": 100 * m.mean(), "model_mpjpe_1000_mm": err_m[m].mean(),
                 "zero_velocity_mpjpe_1000_mm": err_z[m].mean(),
                 "model_below_zero_velocity_pct": 100 * (1 - err_m[m].mean() / err_z[m].mean()),
                 "share_of_zero_velocity_error_pct": 100 * err_z[m].sum() / err_z.sum()})
t = pd.DataFrame(rows)
t.to_csv(out / "predictability.csv", index=False)
md = ["# Where the 1 s error comes from (synthetic test split)", "",
      f"Regenerate: `python experiments/default_run/predictability.py <best.ckpt>` (here: `{ckpt}`).", "",
      __doc__.split("\n\n")[1].replace("\n", " "), "", t.to_markdown(index=False, floatfmt=".1f"), ""]
(out / "predictability.md").write_text("\n".join(md))
print("\n".join(md))
