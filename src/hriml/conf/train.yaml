# hriml-train: the seed's pose forecaster (Time2Vec 64 + attention + residual + Bi-GRU) on synthetic data.
# Groups: task (forecast | pose3d | action | qtc_hmm: what is trained, a task object built from its _target_ with
# its own settings and groups, conf/task/*.yaml), logger, experiment (paper-table presets), hydra/launcher. The
# forecast task brings the data, model, trainer and callbacks groups; task=pose3d the trainer and callbacks.
defaults:
  - _self_
  - logger: mlflow
  - task: forecast
  - experiment: null

seed: 0
threads: null          # torch intra-op threads (null: torch's default); sweeps set 1 per job

hydra:
  run:
    dir: outputs/train/${now:%Y-%m-%d_%H-%M-%S}_${task.name}_s${seed}
  sweep:
    dir: multirun/${now:%Y-%m-%d_%H-%M-%S}
    subdir: ${hydra.job.num}_${task.name}_s${seed}
  job:
    chdir: false
