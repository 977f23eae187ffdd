# @package _global_
# hriml-train task=pose3d: the multi-person 3D pose CNN of seed 002 (§3.3) on rendered synthetic scenes.
# (hriml.training.tasks.Pose3DTask, trained by the shared Lightning trainer: the trainer and callbacks groups.)
#   hriml-train task=pose3d                                   # about 35 min on 2 CPU cores
#   hriml-train task=pose3d trainer.max_steps=200 pose3d.data.train_scenes=20     # a quick look
defaults:
  - /trainer: default
  - /callbacks: default
  - _self_

task:
  _target_: hriml.training.tasks.Pose3DTask
  name: pose3d
ckpt_path: null             # resume: a checkpoint file, or "last" for <run dir>/checkpoints/last.ckpt
pose3d:
  data:
    train_scenes: 300       # scenes of 1, 2, 3, 4 people in turn; seeds disjoint between splits
    val_scenes: 8
    test_scenes: 48
    frames_per_scene: 8     # frames per scene, 1 / fps s apart
    fps: 2.0
    people: [1, 2, 3, 4]
    batch_size: 8
    channels: [depth, thermal]   # the privacy-preserving sensors (no RGB)
    t_pose_share: 0.0       # chance a person holds the operators' T-pose for part of a scene (all splits)
  net:                      # hriml.models.pose3d.Pose3DNet (in_channels follows data.channels)
    width: 1.0
    stages: 2               # intermediate supervision on every stage
    head_channels: 64
    res_blocks: 2
    coords: true            # CoordConv channels for the 3D branch (absolute x, y need the pixel position)
    input_skip: false       # the input image at the map pixels into the 3D branch (experiments/pose3d)
  loss:                     # Eq. 6: w_2D L_2D + w_loc L_loc + w_sup L_sup (pixel sums taken as means)
    w_2d: 50.0              # heatmaps / PAFs are mostly zero: a mean-per-pixel L2 needs this weight to
    w_loc: 1.0              #   pull as hard as the location maps' masked mean (m^2)
    w_sup: 0.1
  optim:
    lr: 0.002
    weight_decay: 0.0
    scheduler: cosine
  evaluate:
    match_px: 20.0          # a found person matches a true one within this mean joint pixel distance
    figures: true
trainer:
  max_steps: 4000
  val_check_interval: 500
  deterministic: false
callbacks:
  model_checkpoint:
    monitor: val/mpjpe_mm
    mode: min
  progress_bar:
    refresh_rate: 50
logger:
  experiment_name: hriml-pose3d
  run_name: pose3d-s${seed}
hydra:
  run:
    dir: outputs/train/${now:%Y-%m-%d_%H-%M-%S}_pose3d_s${seed}
