"""Deployment: one Predictor protocol (PyTorch, ONNX Runtime), ONNX export with parity checks, online
prediction from a live stream, and run-time benchmarks.

``from hriml.runtime import load_predictor`` opens a checkpoint or an exported ONNX file.
"""

from hriml.runtime.predictor import OnnxPredictor, Predictor, TorchPredictor, load_predictor

__all__ = ["Predictor", "TorchPredictor", "OnnxPredictor", "load_predictor"]
