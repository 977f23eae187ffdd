seed: 0
threads: null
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
  figures: true
data:
  _target_: hriml.data.datamodule.ForecastDataModule
  source: synthetic
  fps: 15
  past_s: 2.0
  future_s: 1.0
  layout: INHARD17
  batch_size: 8
  eval_batch_size: 256
  train_stride: 1
  eval_stride: 5
  num_workers: 0
  observed: null
  synthetic:
    n_subjects: 16
    sequences_per_subject: 6
    duration_s: 40.0
    generate_fps: 120.0
    seed: 0
    val_subjects:
    - S13
    - S14
    test_subjects:
    - S15
    - S16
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
  val_check_interval: 500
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
  enabled: true
  experiment_name: hriml-forecast
  tracking_uri: null
  run_name: seq2seq_t2v64-s0
task:
  name: forecast
