"""ONNX export of the multi-person 3D pose CNN (:class:`hriml.models.pose3d.Pose3DNet`) with a parity check.

The graph takes ``image (B, C, H, W)`` (batch, height and width dynamic) and returns the last stage's
``heatmaps``, ``pafs`` and ``locmaps``. Export is refused (:class:`~hriml.runtime.export.ParityError`, no file
left behind) unless ONNX Runtime matches PyTorch within ``tolerance`` on inputs of other batch sizes and
image sizes than the export example. TorchScript exporter (``dynamo=False``), as for the forecasters.

The file carries ``hriml.*`` metadata, so any hriml loader can tell what it is: ``format_version``, ``kind``
(``hriml.pose3d/1``), ``role`` (``pose3d_cnn``), ``in_channels``, ``outputs`` (JSON), ``opset``,
``tolerance``, ``parity_max_abs``, ``torch_version``, ``exported_at``. It is written through a temporary file
in the target folder (:func:`hriml.files.atomic_path`: the usual ``0666 & ~umask`` permissions).
"""

from __future__ import annotations

import json
from datetime import datetime, timezone
from pathlib import Path

import numpy as np
import torch

from hriml import kinds
from hriml.files import atomic_path
from hriml.runtime.export import ParityError
from hriml.runtime.predictor import FORMAT_VERSION, META_PREFIX

__all__ = ["export_pose3d", "ROLE"]

OUTPUTS = ("heatmaps", "pafs", "locmaps")
ROLE = "pose3d_cnn"


class _LastStage(torch.nn.Module):
    def __init__(self, net):
        super().__init__()
        self.net = net

    def forward(self, image):
        o = self.net(image)[-1]
        return o["heatmaps"], o["pafs"], o["locmaps"]


def _add_metadata(model, in_channels: int, opset: int, tolerance: float, parity_max_abs: float) -> None:
    """Add the ``hriml.*`` metadata of a 3D pose CNN export to the ONNX ``model``."""
    meta = {"format_version": FORMAT_VERSION, "kind": kinds.POSE3D, "role": ROLE, "in_channels": in_channels,
            "outputs": json.dumps(list(OUTPUTS)), "opset": int(opset), "tolerance": repr(float(tolerance)),
            "parity_max_abs": repr(float(parity_max_abs)), "torch_version": torch.__version__,
            "exported_at": datetime.now(timezone.utc).isoformat()}
    for k, v in meta.items():
        entry = model.metadata_props.add()
        entry.key, entry.value = META_PREFIX + k, str(v)
    model.producer_name, model.producer_version = "hriml", str(FORMAT_VERSION)


def export_pose3d(net, path, example_hw=(256, 455), tolerance: float = 1e-4, opset: int = 17,
                  checks=((1, 256, 455), (2, 128, 200), (3, 192, 320)), threads: int | None = 1) -> dict:
    """Write ``path`` (atomically) and return ``{"path", "max_error", "parity": {(B, H, W): err}, "nodes"}``."""
    import onnx  # export only: loading a model needs no onnx
    import onnxruntime as ort  # parity check only

    path = Path(path)
    was_training = net.training
    model = _LastStage(net).eval()  # the wrapper in eval mode keeps the net in eval mode after export
    C = net.backbone.stem[0].in_channels
    x = torch.randn(2, C, *example_hw)
    try:
        with atomic_path(path) as tmp:
            torch.onnx.export(model, (x,), str(tmp), dynamo=False, opset_version=opset, input_names=["image"],
                              output_names=list(OUTPUTS),
                              dynamic_axes={"image": {0: "B", 2: "H", 3: "W"},
                                            **{k: {0: "B", 2: "h", 3: "w"} for k in OUTPUTS}})
            so = ort.SessionOptions()
            if threads:
                so.intra_op_num_threads = int(threads)
            sess = ort.InferenceSession(str(tmp), so, providers=["CPUExecutionProvider"])
            rng = np.random.default_rng(0)
            parity = {}
            for B, H, W in checks:
                xi = rng.standard_normal((B, C, H, W)).astype(np.float32)
                got = sess.run(None, {"image": xi})
                with torch.no_grad():
                    ref = model(torch.from_numpy(xi))
                parity[(B, H, W)] = max(float(np.abs(g - r.numpy()).max()) for g, r in zip(got, ref))
            worst = max(parity, key=parity.get)
            if parity[worst] > tolerance:
                raise ParityError(f"export_pose3d: ONNX Runtime differs from PyTorch by {parity[worst]:.3g} (> "
                                  f"{tolerance:g}) on an input of shape {worst}; nothing was written",
                                  parity[worst], {"shape": worst})
            onnx_model = onnx.load(str(tmp))
            _add_metadata(onnx_model, int(C), opset, tolerance, parity[worst])
            onnx.save(onnx_model, str(tmp))
    finally:
        net.train(was_training)
    return {"path": path, "max_error": max(parity.values()), "parity": parity, "nodes": len(onnx_model.graph.node)}
