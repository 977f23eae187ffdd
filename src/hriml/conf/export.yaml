# hriml-export ckpt=<path>: a trained model as ONNX, refused unless ONNX Runtime matches PyTorch.
# The kind is read from the file: a forecaster or 3D pose CNN Lightning checkpoint (hriml-train, task=pose3d)
# or an action classifier (action_classifier.pt of hriml-train task=action).
# Mixture (beam search) forecasters also get <stem>.encoder.onnx and <stem>.decoder_step.onnx next to <stem>.onnx.
ckpt: ???              # e.g. outputs/train/<run>/checkpoints/best.ckpt or outputs/train/<run>/action_classifier.pt
out: null              # null: <run>/export/<model>.onnx (<model>: the forecaster's name, pose3d, action_classifier)
opset: 17
# tolerance and batch_sizes below are the forecaster's defaults; left as they are, pose3d and action use
# their own: pose3d tolerance 1e-4 (max abs over heatmaps, PAFs, location maps) at (batch, H, W) (1, 256, 455),
# (2, 128, 200), (3, 192, 320); action tolerance 1e-5 (max abs of the logits) at batches 1, 7, 64.
# Set on the command line, they apply to every kind (pose3d: the batches cycle over those image sizes).
tolerance: 1.0e-4      # parity: max |ORT - PyTorch| in metres, over every joint, frame and window
batch_sizes: [1, 3, 16]  # parity batch sizes (the export example has batch 2)
lengths: null          # forecasters only: parity input lengths in frames (null: t_in and t_in + 7)
mlflow: true           # log the files to the checkpoint run's MLflow entry (<run>/metrics.json mlflow_run_id),
                       # and a forecaster as that run's MLflow model (signature, input example)
register: null         # forecasters: a name to register the MLflow model under (a new version); then
                       # load_predictor("models:/<name>@<alias>") opens it
alias: candidate       # the alias set on the new version

hydra:
  run:
    dir: outputs/export/${now:%Y-%m-%d_%H-%M-%S}
  job:
    chdir: false
