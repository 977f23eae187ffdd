# Checkpoints go to <run dir>/checkpoints: best.ckpt (lowest val MPJPE at 1000 ms, saved at validation) and
# last.ckpt (for resume: every last_checkpoint.every_s seconds or every_n_steps steps, after each validation,
# at the end and on SIGTERM, so a kill loses at most a minute of training).
model_checkpoint:
  _target_: lightning.pytorch.callbacks.ModelCheckpoint
  filename: best
  monitor: val/mpjpe_mm_1000
  mode: min
  save_last: false
  save_top_k: 1
  auto_insert_metric_name: false
last_checkpoint:
  _target_: hriml.training.callbacks.LastCheckpoint
  every_s: 60
  every_n_steps: null
rng_state:                 # RNG states in each checkpoint: a resumed run draws what the uninterrupted one would
  _target_: hriml.training.callbacks.RngState
progress_bar:
  _target_: lightning.pytorch.callbacks.TQDMProgressBar
  refresh_rate: 25
