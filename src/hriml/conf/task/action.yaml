# @package _global_
# hriml-train task=action: the action classifier of seed 002 (§3.4, §5.2): five linear layers with ReLU on
# one person's 2D joint pixels (T-Pose, Sit, Stand, Operate), on the synthetic data of hriml.data.actions.
# (hriml.training.tasks.ActionTask, trained by the shared Lightning trainer: trainer/action.yaml and
# callbacks/action.yaml; the composed config holds its keys, seed, threads, logger.)
#   hriml-train task=action                                   # about 1 min on 2 CPU cores
#   hriml-train task=action action.epochs=10 action.n_per_class=1000     # a quick look
#   hriml-train task=action hydra.run.dir=<a run folder> ckpt_path=last  # resume an interrupted run
# The run folder gets action_classifier.pt, confusion.{csv,md}, metrics.json, config.yaml and
# checkpoints/last.ckpt (and MLflow).
defaults:
  - /trainer: action
  - /callbacks: action
  - _self_

task:
  _target_: hriml.training.tasks.ActionTask
  name: action
ckpt_path: null              # resume: a checkpoint file, or "last" for <run dir>/checkpoints/last.ckpt
action:
  n_per_class: 8000          # samples per action (4 actions), spread evenly over n_subjects subjects
  epochs: 100                # §5.2: Adagrad, lr 3e-3, batch 512, cross-entropy, 100 epochs
  batch_size: 512
  lr: 0.003
  hidden: [256, 256, 128, 64]  # the four hidden widths of the five linear layers (the seed gives none)
  n_subjects: 16
  test_subjects: 4           # held out by subject (drawn with the seed), never seen in training
  log_every: 10              # a progress line every this many epochs (0: none)
logger:
  experiment_name: hriml-action
  run_name: action-s${seed}
hydra:
  run:
    dir: outputs/train/${now:%Y-%m-%d_%H-%M-%S}_action_s${seed}
