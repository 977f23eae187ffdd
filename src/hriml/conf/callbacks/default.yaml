# Checkpoints go to <run dir>/checkpoints: best.ckpt (lowest val MPJPE at 1000 ms) and last.ckpt (for resume).
model_checkpoint:
  _target_: lightning.pytorch.callbacks.ModelCheckpoint
  filename: best
  monitor: val/mpjpe_mm_1000
  mode: min
  save_last: true
  save_top_k: 1
  auto_insert_metric_name: false
progress_bar:
  _target_: lightning.pytorch.callbacks.TQDMProgressBar
  refresh_rate: 25
