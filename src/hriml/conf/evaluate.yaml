# hriml-evaluate ckpt=<path>: a trained forecaster and the zero/constant-velocity baselines on a data set.
# The checkpoint fixes the frame rate, window lengths and joint layout; the data group says where poses come from.
defaults:
  - _self_
  - data: synthetic

ckpt: ???              # a checkpoint of hriml-train (outputs/train/<run>/checkpoints/best.ckpt) or an ONNX file of hriml-export
split: test            # synthetic: train / val / test; bvh and csv files are all test data
beam_width: null       # beam search width for mixture models (null: the model config's beam_width)
radius: 0.10           # accuracy = share of predicted joints within this many metres
threads: null
out_dir: null          # null: the Hydra run folder
figures: true
animate: false         # true: animations/window_<i>.gif, past / truth / forecast (and beams) in 3D
animate_windows: null  # window indices to animate, e.g. [0,12]; null: the first window of each file (<= 4)
title: null
mlflow: true           # log this evaluation as its own run of experiment hriml-evaluate (tagged with the model's run)

hydra:
  run:
    dir: outputs/evaluate/${now:%Y-%m-%d_%H-%M-%S}
  job:
    chdir: false
