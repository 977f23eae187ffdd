#!/usr/bin/env bash
# The default model (trained only on synthetic data) on real motion capture: ../shared/data/mocap/ (CMU).
# usage: bash experiments/mocap_eval/run.sh <checkpoint> [mocap folder]
# Writes experiments/mocap_eval/{all,<file>}/summary.{md,csv} and experiments/mocap_eval/summary.md.
set -euo pipefail
ckpt=${1:?usage: run.sh <checkpoint> [mocap folder]}
mocap=${2:-../shared/data/mocap}
out=experiments/mocap_eval
hriml-evaluate ckpt="$ckpt" data=bvh "data.paths=[$mocap]" out_dir=$out/all title="default model on all mocap files"
for f in "$mocap"/*.bvh; do
  name=$(basename "$f" .bvh)
  hriml-evaluate ckpt="$ckpt" data=bvh "data.paths=[$f]" out_dir=$out/$name figures=false title="$name"
done
python - "$out" <<'PY'
import json, sys
from pathlib import Path
import pandas as pd
out = Path(sys.argv[1])
rows = []
for d in sorted(p for p in out.iterdir() if (p / "summary.csv").is_file()):
    s = pd.read_csv(d / "summary.csv")
    m = json.loads((d / "metrics.json").read_text())
    for _, r in s.iterrows():
        rows.append({"data": d.name, "windows": m["n_windows"], "method": r["method"],
                     **{k: r[k] for k in s.columns if k != "method"}})
t = pd.DataFrame(rows)
t.to_csv(out / "summary.csv", index=False)
m = json.loads((out / "all" / "metrics.json").read_text())
md = ["# The default forecaster on real motion capture (CMU)", "",
      "Regenerate: `bash experiments/mocap_eval/run.sh <best.ckpt of hriml-train>` (from the repository root).", "",
      f"Model: `{m['model']}` trained by `hriml-train` on synthetic data only ({m['ckpt']}); data: the five BVH files of "
      "`../shared/data/mocap/` (raw CMU, the PyMO walk, three CMU clips on the CC_Base rig), resampled to 15 FPS, "
      "INHARD17 joints, windows every 5 frames.",
      "MPJPE in mm; acc = share of predicted joints within 10 cm at that horizon (330 ms -> frame 5, 720 ms -> 11, 1000 ms -> 15).", "",
      t.to_markdown(index=False, floatfmt=".1f"), ""]
(out / "summary.md").write_text("\n".join(md))
print("\n".join(md))
PY
