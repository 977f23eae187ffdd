"""The T-pose ablation of experiments/pose3d: the default and the T-pose-trained CNN (outputs/train/pose3d_default,
outputs/train/pose3d_tpose), each on plain and on T-pose test scenes -> ablation_t_pose.{csv,md}. Run from the
repository root after both trainings (see README.md here)."""
import logging
from pathlib import Path

import pandas as pd
from omegaconf import OmegaConf

from hriml.tables import write_table
from hriml.training.pose3d_module import report_pose3d

logging.basicConfig(level=logging.WARNING)
rows = []
for model in ("pose3d_default", "pose3d_tpose"):
    cfg = OmegaConf.load(f"outputs/train/{model}/config.yaml")
    tc = OmegaConf.to_container(cfg.pose3d, resolve=True)
    for share in (0.0, 0.25):
        out = Path(f"outputs/eval/{model}_tpose{share:g}")
        data = {**tc["data"], "seed": int(cfg.seed), "t_pose_share": share}
        m = report_pose3d(f"outputs/train/{model}/checkpoints/best.ckpt", out, data,
                          {**tc["evaluate"], "figures": False})
        for o in ("depth", "paf"):
            trained = "plain scenes" if model == "pose3d_default" else "scenes with T-poses (t_pose_share 0.25)"
            rows.append({"trained on": trained,
                         "test scenes": "plain" if share == 0 else "with T-poses (0.25)", "order": o,
                         "detected_pct": m[f"{o}/detected_pct"], "mpjpe_mm": m[f"{o}/mpjpe_mm"],
                         "mpjpe_visible_mm": m[f"{o}/mpjpe_visible_mm"], "mpjpe_hidden_mm": m[f"{o}/mpjpe_hidden_mm"]})
df = pd.DataFrame(rows)
write_table(df, Path("experiments/pose3d"), "ablation_t_pose",
            "Training scenes with operators' T-poses (pose3d.data.t_pose_share) vs without, on both kinds of test scenes",
            ["same recipe and seed (0), 4000 steps each, 2-core Xeon; 48 test scenes (384 frames) per test set",
             "commands: hriml-train task=pose3d [pose3d.data.t_pose_share=0.25] hydra.run.dir=outputs/train/<run>; "
             "evaluation: python experiments/pose3d/ablation_t_pose.py (report_pose3d of each model on each test set)"])
print(open("experiments/pose3d/ablation_t_pose.md").read())
