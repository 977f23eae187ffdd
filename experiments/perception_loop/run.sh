#!/usr/bin/env bash
# Regenerates experiments/perception_loop/: the whole perception chain of seed 002 (CNN -> Algorithm 1 ->
# action classifier -> skeleton tracker) on rendered frames inside the multi-human tasks, against the
# noisy-truth perception, with per-stage time per frame and the end-to-end latency (hriml-replay
# scenario=multihuman_perception). Needs the 3D pose CNN of experiments/pose3d/run.sh (trained and exported
# to outputs/train/pose3d_default); trains the action classifier here if it is missing (about 1 min).
set -euo pipefail
cd "$(dirname "$0")/../.."
out=experiments/perception_loop
cnn=${CNN:-outputs/train/pose3d_default/export/pose3d.onnx}   # CNN=<onnx> to replay another model
act=outputs/train/action_default/action_classifier.pt
[ -f "$cnn" ] || { echo "no $cnn: run experiments/pose3d/run.sh first" >&2; exit 2; }
[ -f "$act" ] || hriml-train task=action hydra.run.dir=outputs/train/action_default
hriml-replay scenario=multihuman_perception scenario.pose3d_model="$cnn" out_dir="$out/safety_dynamic"
hriml-replay scenario=multihuman_perception scenario.maps=ground_truth out_dir="$out/safety_dynamic_oracle"
hriml-replay scenario=multihuman_perception scenario.task=multi_operator scenario.pose3d_model="$cnn" \
  scenario.action_model="$act" out_dir="$out/multi_operator"
hriml-replay scenario=multihuman_perception scenario.task=multi_operator scenario.maps=ground_truth \
  scenario.action_model="$act" out_dir="$out/multi_operator_oracle"
