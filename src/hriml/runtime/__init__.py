"""Deployment: one Predictor protocol (PyTorch, ONNX Runtime), ONNX export with parity checks, online prediction, benchmarks."""
