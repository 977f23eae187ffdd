# The action classifier's callbacks (task=action). checkpoints/last.ckpt is written at the end of every epoch
# (there is no validation split, so the best checkpoint is the last one); resume a run with
# hydra.run.dir=<its folder> ckpt_path=last. A kill loses at most the epoch in progress.
epoch_checkpoint:
  _target_: lightning.pytorch.callbacks.ModelCheckpoint
  filename: last
  monitor: null
  save_top_k: 1
  every_n_epochs: 1
  save_on_train_epoch_end: true
  enable_version_counter: false   # always last.ckpt, overwritten
rng_state:                 # RNG states in each checkpoint: a resumed run draws what the uninterrupted one would
  _target_: hriml.training.callbacks.RngState
epoch_log:                 # the mean training loss of each epoch (kept in the checkpoints), a line every n epochs
  _target_: hriml.training.action_module.EpochLog
  every: ${action.log_every}
