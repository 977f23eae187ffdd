seed: 0
threads: 1
ckpt_path: null
optim:
  lr: 0.005
  weight_decay: 0.0
  scheduler: cosine
augment:
  input_noise_m: null
evaluate:
  split: test
  radius: 0.1
  figures: false
data:
  _target_: hriml.data.datamodule.ForecastDataModule
  source: cmu
  root: ../shared/data/cmu
  include_bvh: true
  joint_map: auto
  check_units: true
  fps: 15
  past_s: 2.0
  future_s: 1.0
  layout: UPPER8
  batch_size: 8
  eval_batch_size: 256
  train_stride: 1
  eval_stride: 5
  num_workers: 0
  observed: null
  val_trials:
  - '03_03'
  test_trials:
  - '01_14'
  val_subjects: null
  test_subjects: null
model:
  name: seq2seq_t2v64
  net:
    _target_: hriml.models.seq2seq.Seq2SeqForecaster
    hidden_size: 40
    num_layers: 1
    residual: true
    bidirectional: true
    attention: true
    time2vec: 64
    dropout: 0.1
    output: point
    input_velocity: true
  canonicalize: translate_yaw
  nll_weight: 1.0
  scale: isotropic
  loss: mse
trainer:
  _target_: lightning.Trainer
  accelerator: cpu
  devices: 1
  max_steps: 3000
  max_epochs: -1
  val_check_interval: 250
  check_val_every_n_epoch: null
  gradient_clip_val: 1.0
  deterministic: true
  log_every_n_steps: 50
  num_sanity_val_steps: 0
  enable_model_summary: false
callbacks:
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
  rng_state:
    _target_: hriml.training.callbacks.RngState
  progress_bar:
    _target_: lightning.pytorch.callbacks.TQDMProgressBar
    refresh_rate: 25
logger:
  enabled: false
  experiment_name: null
  tracking_uri: null
  run_name: null
task:
  name: forecast
