ckpt: outputs/train/default_run_20261212_062510/checkpoints/best.ckpt
split: test
beam_width: null
radius: 0.1
threads: null
out_dir: experiments/mocap_eval/cmu_01_01
figures: false
title: cmu_01_01
data:
  _target_: hriml.data.datamodule.ForecastDataModule
  source: bvh
  paths:
  - ../shared/data/mocap/cmu_01_01.bvh
  joint_map: auto
  scale: null
  fps: 15
  past_s: 2.0
  future_s: 1.0
  layout: INHARD17
  batch_size: 8
  eval_batch_size: 256
  train_stride: 1
  eval_stride: 5
  num_workers: 0
  val_files: null
  test_files: null
