# @package _global_
# The recipe for real motion capture (issue 14): siMLPe on CMU, chosen on the CMU validation trials by
# experiments/real_motion/ablation.py (ablation.md) and reported on a held-out subject and the mocap test files
# by experiments/real_motion/run.py (results.md: rows "simlpe poseroot_mirror_phases_b64_lr1e2"). 88 s on 2 cores.
#   hriml-train experiment=real_motion data.root=../shared/data/cmu          # your CMU folder: data.root=...
#   hriml-train experiment=real_motion data.root=... init_from=<a synthetic run's best.ckpt>   # synthetic -> real
defaults:
  - override /data: cmu
  - override /model: simlpe

data:
  layout: UPPER8          # the seed's eight upper-body joints
  batch_size: 64          # siMLPe is small: a larger batch sees 8x the windows in the same 3000 steps
  train_phases: 8         # every 15 FPS sampling phase of the 120 FPS captures
optim:
  lr: 0.01                # the best of 3e-4 (official) / 1e-3 / 3e-3 / 1e-2 on the validation trials (ablation.md):
                          # at 3000 steps the official rate under-fits; 1e-2 is the grid's edge
model:
  loss: pose_root         # pose-relative MPJPE + the neck's error, each its own term
augment:
  mirror: true            # left-right mirrored windows, half of each batch
trainer:
  val_check_interval: 250
logger:
  experiment_name: real_motion
