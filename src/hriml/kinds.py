"""The ``kind`` strings that tag every file hriml writes for a model (checkpoints' hyper-parameters, ONNX
``hriml.kind`` metadata), on the ground floor: a runtime that only reads a file's kind imports nothing heavy."""

from __future__ import annotations

__all__ = ["FORECASTER", "POSE3D", "ACTION_CLASSIFIER", "QTC_HMM"]

FORECASTER = "hriml.pose_forecaster/1"
POSE3D = "hriml.pose3d/1"
ACTION_CLASSIFIER = "hriml.action_classifier/1"
QTC_HMM = "qtc_hmm"
