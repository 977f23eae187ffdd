#!/usr/bin/env bash
# Regenerates experiments/pose3d/: trains the 3D pose CNN with the default recipe (hriml-train task=pose3d,
# about 35 min on 2 CPU cores), exports it with the parity check, and copies the test-scene tables and
# figures here. Extra arguments go to hriml-train (e.g. trainer.max_steps=1000).
set -euo pipefail
cd "$(dirname "$0")/../.."
run=outputs/train/pose3d_default
out=experiments/pose3d
hriml-train task=pose3d hydra.run.dir="$run" "$@"
hriml-export ckpt="$run/checkpoints/best.ckpt"
mkdir -p "$out/figures"
for t in summary by_occlusion by_people order_comparison association_time; do
  cp "$run/$t.csv" "$run/$t.md" "$out/"
done
cp "$run/metrics.json" "$out/"
cp "$run"/figures/*.png "$out/figures/"
echo "tables in $out; model in $run/checkpoints/best.ckpt and $run/export/pose3d.onnx"
