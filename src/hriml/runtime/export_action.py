"""ONNX export of the action classifier (:class:`hriml.models.action.ActionClassifier`) with a parity check.

The graph is ``ActionClassifier.forward``: input ``features (B, 3 J)`` float32 — the rows of
:func:`hriml.models.action.features_2d` (normalised 2D joints, NaN -> 0, then one visibility flag per joint) —
output ``logits (B, n_classes)`` over ``hriml.data.actions.ACTIONS``; the batch axis is dynamic. Normalising
the pixels (and refusing a person with no neck or pelvis) stays outside the graph, in ``features_2d``.

Parity: before anything appears at ``path``, ONNX Runtime runs against PyTorch (eval mode) at every batch
size of ``batch_sizes`` (other than the export example's, 2) on two input sets: ``samples``, the features of
seeded :func:`~hriml.data.actions.make_action_dataset` people (with their missing joints), and ``random``,
Gaussian coordinates with random visibility flags. Beyond ``tolerance`` (max abs difference of the logits)
:class:`~hriml.runtime.export.ParityError` names the worst case and nothing is written; the file is written
through a temporary file and ``os.replace`` (:func:`hriml.files.atomic_write`: the usual ``0666 & ~umask``
permissions).

The file carries ``hriml.*`` metadata: ``kind``, ``role`` (``action_classifier``), ``actions`` (JSON, the
logits' order), ``n_joints``, ``n_features``, ``input`` (how the features are made), ``hidden`` (JSON),
``opset``, ``tolerance``, ``parity_max_abs`` and ``parity`` (JSON), ``source_checkpoint``, ``exported_at``.
Exporter: the TorchScript one (``dynamo=False``, shared with the forecasters' export).
"""

from __future__ import annotations

import json
from datetime import datetime, timezone
from pathlib import Path

import numpy as np
import onnx
import torch

from hriml import kinds
from hriml.data.actions import ACTIONS, make_action_dataset
from hriml.files import atomic_write
from hriml.models.action import features_2d
from hriml.runtime.export import ParityError, _export_bytes, _ort_nodes, _session
from hriml.runtime.predictor import FORMAT_VERSION, META_PREFIX

__all__ = ["export_action", "parity_features", "ROLE"]

ROLE = "action_classifier"
EXAMPLE_BATCH = 2  # the export example's batch size; parity runs at others


def parity_features(n_joints: int, batch: int, seed: int = 0) -> dict[str, np.ndarray]:
    """``{"samples": (batch, 3 J), "random": (batch, 3 J)}`` float32: features of seeded synthetic people
    (some with joints missing) and Gaussian coordinates with random visibility flags."""
    X, _, _ = make_action_dataset(max(1, -(-batch // 4)), seed=seed + 17)
    feats, ok = features_2d(X)
    feats = feats[ok] if ok.sum() >= batch else feats
    rng = np.random.default_rng(seed + batch)
    samples = feats[rng.permutation(len(feats))[:batch]]
    coords = rng.normal(0.0, 1.5, (batch, 2 * n_joints))
    vis = rng.integers(0, 2, (batch, n_joints))
    return {"samples": samples.astype(np.float32), "random": np.concatenate([coords, vis], 1).astype(np.float32)}


def _run_logits(session, x: np.ndarray) -> np.ndarray:  # the hook the tests patch to corrupt ORT's output
    return session.run(["logits"], {"features": x})[0]


def export_action(net, path, tolerance: float = 1e-5, opset: int = 17, batch_sizes=(1, 7, 64),
                  source: str | Path | None = None) -> dict:
    """Write ``net`` to ``path`` (atomically, after the parity check) and return ``{"path", "max_error",
    "parity": {(inputs, B): max abs logit difference}, "nodes", "nodes_ort", "tolerance"}``."""
    path = Path(path)
    if not (isinstance(tolerance, (int, float)) and tolerance >= 0 and np.isfinite(tolerance)):
        raise ValueError(f"export_action: tolerance must be a finite number >= 0 (logits), got {tolerance!r}")
    if int(opset) != opset or not 14 <= opset <= 20:
        raise ValueError(f"export_action: opset must be an integer in 14..20, got {opset!r}")
    batch_sizes = tuple(int(b) for b in batch_sizes)
    if not batch_sizes or min(batch_sizes) < 1:
        raise ValueError(f"export_action: batch_sizes must be positive integers, got {batch_sizes!r}")
    if path.suffix != ".onnx":
        raise ValueError(f"export_action: path={path}: the export file must end in .onnx")

    was_training = net.training
    net.eval()
    try:
        example = torch.from_numpy(parity_features(net.n_joints, EXAMPLE_BATCH, seed=99)["samples"])
        graph = _export_bytes(net, (example,), ["features"], ["logits"],
                              {"features": {0: "batch"}, "logits": {0: "batch"}}, int(opset))
        model = onnx.load_from_string(graph)
        onnx.checker.check_model(model)
        session = _session(graph)
        parity: dict[tuple[str, int], float] = {}
        for B in batch_sizes:
            for name, x in parity_features(net.n_joints, B, seed=B).items():
                with torch.no_grad():
                    ref = net(torch.from_numpy(x)).numpy()
                got = _run_logits(session, x)
                if got.shape != ref.shape or not np.isfinite(got).all():
                    raise ParityError(f"export_action: ONNX Runtime gave logits of shape {got.shape} (finite: "
                                      f"{bool(np.isfinite(got).all())}), PyTorch {ref.shape}, on {name} inputs at "
                                      f"batch {B}; nothing was written to {path}", float("inf"),
                                      {"inputs": name, "batch": B})
                parity[(name, B)] = float(np.abs(got.astype(np.float64) - ref).max())
    finally:
        net.train(was_training)
    worst = max(parity, key=parity.get)
    if parity[worst] > tolerance:
        raise ParityError(f"export_action: ONNX Runtime differs from PyTorch by {parity[worst]:.3g} (logits) > "
                          f"tolerance {tolerance:g} on {worst[0]} inputs at batch {worst[1]}; nothing was written "
                          f"to {path}", parity[worst], {"inputs": worst[0], "batch": worst[1]})

    meta = {"format_version": FORMAT_VERSION, "kind": kinds.ACTION_CLASSIFIER, "role": ROLE,
            "actions": json.dumps(list(ACTIONS)), "n_joints": net.n_joints, "n_features": net.n_features,
            "input": "hriml.models.action.features_2d: normalise_2d coordinates (NaN -> 0), visibility flags",
            "hidden": json.dumps(list(net.hidden)), "opset": int(opset), "tolerance": repr(float(tolerance)),
            "parity_max_abs": repr(parity[worst]),
            "parity": json.dumps({f"{n}_B{b}": v for (n, b), v in parity.items()}),
            "source_checkpoint": str(Path(source).resolve()) if source else "",
            "exported_at": datetime.now(timezone.utc).isoformat(), "torch_version": torch.__version__}
    for k, v in meta.items():
        entry = model.metadata_props.add()
        entry.key, entry.value = META_PREFIX + k, str(v)
    model.producer_name, model.producer_version = "hriml", str(FORMAT_VERSION)
    data = model.SerializeToString()
    nodes_ort = _ort_nodes(data)
    try:
        atomic_write(path, lambda tmp: Path(tmp).write_bytes(data))
    except OSError as e:
        raise ValueError(f"export_action: cannot write {path} ({type(e).__name__}: {e}); "
                         "pass a writable path") from None
    return {"path": path, "max_error": parity[worst], "parity": parity, "nodes": len(model.graph.node),
            "nodes_ort": nodes_ort, "tolerance": float(tolerance)}
