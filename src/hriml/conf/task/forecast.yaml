# @package _global_
# hriml-train task=forecast (the default): the seed-001 pose forecaster (hriml.training.tasks.ForecastTask),
# trained by the shared Lightning trainer. Its groups: data, model, trainer, callbacks; its keys below.
defaults:
  - _self_
  - /data: synthetic
  - /model: seq2seq_t2v64
  - /trainer: default
  - /callbacks: default

task:
  _target_: hriml.training.tasks.ForecastTask
  name: forecast
ckpt_path: null        # resume: a checkpoint file, or "last" for <run dir>/checkpoints/last.ckpt
init_from: null        # fine-tune: start from another run's weights (same model, layout, window), e.g. a
                       # synthetic-pretrained best.ckpt with data=cmu; optimiser and steps start afresh
optim:
  lr: 0.005            # seed §III: Adam, learning rate 0.005
  weight_decay: 0.0
  scheduler: cosine     # cosine decay of lr over trainer.max_steps; none = constant lr
augment:
  # SD (m) of Gaussian noise added to the past poses while training, along the body's lateral, forward and
  # up axes; null = clean. [0.012, 0.035, 0.012] matches the simulated thermal + depth rig facing the
  # person (hriml.sensing; its depth axis is the noisy one), for models replayed by hriml-replay.
  input_noise_m: null
  mirror: false        # mirror half of each training batch left-right (body frame x -> -x, l_/r_ joints swapped)
evaluate:
  split: test          # after training, the best checkpoint is evaluated on this split
  radius: 0.10         # accuracy = share of predicted joints within this many metres
  figures: true

hydra:
  run:
    dir: outputs/train/${now:%Y-%m-%d_%H-%M-%S}_${model.name}_s${seed}
  sweep:
    subdir: ${hydra.job.num}_${model.name}_s${seed}
