#!/usr/bin/env bash
# The default training job as the README runs it, timed; copies its tables and figures here.
# usage: bash experiments/default_run/run.sh   (from the repository root, in the installed environment)
set -euo pipefail
run=outputs/train/default_run_$(date +%Y%m%d_%H%M%S)
start=$(date +%s.%N)
hriml-train hydra.run.dir="$run"
end=$(date +%s.%N)
out=experiments/default_run
mkdir -p $out/figures
cp "$run"/summary.md "$run"/summary.csv "$run"/metrics.json "$run"/metrics.csv "$run"/config.yaml $out/
cp "$run"/figures/*.png $out/figures/
python - "$out" "$start" "$end" "$run" <<'PY'
import json, os, platform, sys
import torch
out, start, end, run = sys.argv[1], float(sys.argv[2]), float(sys.argv[3]), sys.argv[4]
m = json.load(open(f"{out}/metrics.json"))
cpu = next((l.split(":", 1)[1].strip() for l in open("/proc/cpuinfo") if l.startswith("model name")), platform.machine())
zv, model = m["zero_velocity/mpjpe_mm_1000"], m["model/mpjpe_mm_1000"]
lines = [
    "# The default training job", "",
    "Regenerate: `bash experiments/default_run/run.sh` (runs `hriml-train` with no overrides).", "",
    f"- machine: {cpu}, {os.cpu_count()} cores; torch {torch.__version__}",
    f"- wall time of the whole job (data generation, 3000 steps, evaluation, figures, MLflow): {end - start:.0f} s "
    f"(training loop alone: {m['fit_seconds']:.0f} s); target: at most 300 s",
    f"- test split MPJPE at 1000 ms: model {model:.1f} mm vs zero-velocity {zv:.1f} mm "
    f"({100 * (1 - model / zv):.1f} % below zero-velocity; target: at least 25 %)",
    f"- checkpoint: `{run}/checkpoints/best.ckpt`", "",
    open(f"{out}/summary.md").read().split("\n", 2)[2],
    "![wrist trajectories](figures/wrist_trajectories.png)", "", "![error vs horizon](figures/error_vs_horizon.png)", "",
]
open(f"{out}/README.md", "w").write("\n".join(lines))
print("\n".join(lines))
PY
