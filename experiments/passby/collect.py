"""Collect the pass-by runs of ``run.sh`` into ``experiments/passby`` (tables + figures)."""

import json
import shutil
import sys
from pathlib import Path

import pandas as pd

from hriml.files import atomic_write_text

runs, out = Path(sys.argv[1]), Path(sys.argv[2])
(out / "figures").mkdir(parents=True, exist_ok=True)
d = runs / "default"
for name in ("results.csv", "results.md", "confusion_robot_human_tracked.md", "confusion_human_human.md"):
    shutil.copy(d / name, out / name)
for fig in sorted((d / "figures").glob("*.png")):
    shutil.copy(fig, out / "figures" / fig.name)
for name, sub in (("online", "online"), ("online_onnx", "online_onnx"), ("online_jitter_0.01", "online_jitter_0.01")):
    if (runs / sub / "results.md").is_file():
        shutil.copy(runs / sub / "results.md", out / f"{name}.md")
        shutil.copy(runs / sub / "results.csv", out / f"{name}.csv")
        shutil.copy(runs / sub / "timing.csv", out / f"{name}_timing.csv")
        shutil.copy(runs / sub / "figures" / "decision_lead.png", out / "figures" / f"{name}_decision_lead.png")
rows = []
for m in sorted(runs.glob("*/metrics.json")):
    r = json.loads(m.read_text())
    if r.get("task") != "qtc_hmm":
        continue
    rows.append({"run": m.parent.name, "preset": r["preset"],
                 **{f"{s}_side_%": r[f"{s}/side_accuracy"] for s in ("human_human", "robot_human_truth", "robot_human_tracked")},
                 "tracked_ci_low_%": r["robot_human_tracked/side_ci_low"],
                 "tracked_ci_high_%": r["robot_human_tracked/side_ci_high"],
                 "tracked_6class_%": r["robot_human_tracked/class_accuracy"],
                 "train_chain_length": r["train_chain_length"],
                 "tracked_chain_length": r["robot_human_tracked/mean_chain_length"], "fit_s": r["fit_time_s"]})
df = pd.DataFrame(rows)
df = pd.concat([df[df.run == "default"], df[df.run != "default"]])
df.to_csv(out / "ablation.csv", index=False)
atomic_write_text(out / "ablation.md", "# Pass-by ablations: side accuracy (%) by test set\n\n"
                  "Each row is one `hriml-train task=qtc_hmm` run (`run.sh` lists the overrides); 150 test encounters "
                  "per set, 95 % Clopper-Pearson interval for the tracked set.\n\n"
                  + df.to_markdown(index=False, floatfmt=".2f") + "\n")
print((out / "ablation.md").read_text())
