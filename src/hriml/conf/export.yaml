# hriml-export ckpt=<path>: the forecaster as ONNX, refused unless ONNX Runtime matches PyTorch.
# Mixture (beam search) models also get <stem>.encoder.onnx and <stem>.decoder_step.onnx next to <stem>.onnx.
ckpt: ???              # a checkpoint written by hriml-train (e.g. outputs/train/<run>/checkpoints/best.ckpt)
out: null              # null: <run>/export/<model>.onnx next to the checkpoint's run folder
opset: 17
tolerance: 1.0e-4      # parity: max |ORT - PyTorch| in metres, over every joint, frame and window
batch_sizes: [1, 3, 16]  # parity batch sizes (the export example has batch 2)
lengths: null          # parity input lengths in frames (null: t_in and t_in + 7)
mlflow: true           # log the files to the checkpoint run's MLflow entry (<run>/metrics.json mlflow_run_id)

hydra:
  run:
    dir: outputs/export/${now:%Y-%m-%d_%H-%M-%S}
  job:
    chdir: false
