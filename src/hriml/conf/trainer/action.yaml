# The action classifier's trainer (task=action): action.epochs epochs on the CPU (seed 002 §5.2: 100), no
# validation split (the held-out subjects are scored once, after training), no progress bar.
_target_: lightning.Trainer
accelerator: cpu
devices: 1
max_epochs: ${action.epochs}
deterministic: false
log_every_n_steps: 1        # only train/loss is logged, once an epoch; fewer batches than this would warn
enable_progress_bar: false  # the epoch_log callback prints a line every action.log_every epochs instead
enable_model_summary: false
