# Seed §III: 3000 iterations. Validation every 500 steps picks the best checkpoint.
_target_: lightning.Trainer
accelerator: cpu
devices: 1
max_steps: 3000
max_epochs: -1
val_check_interval: 500
check_val_every_n_epoch: null
gradient_clip_val: 1.0
deterministic: true
log_every_n_steps: 50
num_sanity_val_steps: 0
enable_model_summary: false
