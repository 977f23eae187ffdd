"""Operator identification by T-pose (seed 002 §3.4) and the action classifier's loader.

- :func:`identify_operators`: which people become operators, from their action labels over time.
- :func:`load_action_classifier`: the :class:`~hriml.models.action.ActionClassifier` that ``hriml-train
  task=action`` saved (``action_classifier.pt``), read with ``torch.load(weights_only=True)``; no Lightning.

Both are used by the perception chain (:mod:`hriml.perception.chain`) and by the training of the classifier
(:mod:`hriml.training.action_module`).
"""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np

from hriml import kinds
from hriml.data.action_features import ACTIONS, check_pixels, features_2d, labels_of
from hriml.onnx_sessions import open_session

__all__ = ["identify_operators", "load_action_classifier", "OnnxActionClassifier", "MODEL_KIND"]

MODEL_KIND = kinds.ACTION_CLASSIFIER


def load_action_classifier(path, providers=None):
    """The action classifier in ``path``: ``train_action``'s ``.pt`` as an :class:`ActionClassifier` (PyTorch,
    ``torch.load(weights_only=True)``, eval mode) or ``hriml-export``'s ``.onnx`` as an
    :class:`OnnxActionClassifier` (ONNX Runtime on ``providers``, no torch)."""
    if Path(path).suffix.lower() == ".onnx":
        return OnnxActionClassifier(path, providers=providers)
    import torch  # the classifier is a torch module: only loading one needs torch, the ONNX chain does not

    from hriml.models.action import ActionClassifier  # pulls torch (see above)

    p = Path(path)
    if not p.is_file():
        raise FileNotFoundError(f"action checkpoint {p}: no such file")
    ck = torch.load(p, map_location="cpu", weights_only=True)
    if not isinstance(ck, dict) or ck.get("kind") != MODEL_KIND:
        raise ValueError(f"action checkpoint {p}: expected kind {MODEL_KIND!r}, found "
                         f"{ck.get('kind') if isinstance(ck, dict) else type(ck).__name__!r}")
    hp = ck["hparams"]
    net = ActionClassifier(hp["n_joints"], tuple(hp["hidden"]), hp["n_classes"])
    net.load_state_dict(ck["state_dict"])
    return net.eval()


class OnnxActionClassifier:
    """The action classifier's ONNX export (``hriml-export``, :mod:`hriml.runtime.export_action`) on ONNX Runtime:
    the same ``predict`` / ``predict_proba`` as :class:`~hriml.models.action.ActionClassifier`, without torch."""

    def __init__(self, path, providers=None, threads: int | None = 1):
        p = Path(path)
        if not p.is_file():
            raise FileNotFoundError(f"action classifier {p}: no such ONNX file")
        self.session = open_session(p, threads, providers, "action classifier ONNX file")
        meta = self.session.get_modelmeta().custom_metadata_map
        if meta.get("hriml.kind") != MODEL_KIND:
            raise ValueError(f"action classifier {p}: hriml.kind is {meta.get('hriml.kind')!r}, expected "
                             f"{MODEL_KIND!r} (an ONNX file of hriml-export ckpt=<action_classifier.pt>)")
        if json.loads(meta.get("hriml.actions", "[]")) != list(ACTIONS):
            raise ValueError(f"action classifier {p}: its labels {meta.get('hriml.actions')} are not {list(ACTIONS)}")
        self.n_joints = int(meta["hriml.n_joints"])

    def predict_proba(self, X_pixels) -> np.ndarray:
        """Pixels ``(N, J, 2)`` (or ``(J, 2)``) -> class probabilities ``(N, n_classes)``; NaN rows if unknown."""
        feats, ok = features_2d(check_pixels(X_pixels, "X_pixels", self.n_joints))
        logits = self.session.run(["logits"], {"features": feats})[0].astype(np.float64)
        e = np.exp(logits - logits.max(axis=1, keepdims=True))
        p = (e / e.sum(axis=1, keepdims=True)).astype(np.float32)
        p[~ok] = np.nan
        return p

    def predict(self, X_pixels) -> np.ndarray:
        """Pixels -> labels ``(N,)`` int64 indexing ``ACTIONS``; ``-1`` if unknown."""
        return labels_of(self.predict_proba(X_pixels))


def _label_name(v) -> str | None:
    if v is None:
        return None
    if isinstance(v, str):
        return v
    v = int(v)
    return ACTIONS[v] if 0 <= v < len(ACTIONS) else None


def _frames_of(labels_per_person_over_time) -> list[Mapping]:
    """The labels as a list of frames ``{person_id: label}`` (see :func:`identify_operators`)."""
    if isinstance(labels_per_person_over_time, Mapping):
        seqs = {pid: list(v) for pid, v in labels_per_person_over_time.items()}
        T = max((len(v) for v in seqs.values()), default=0)
        return [{pid: v[t] for pid, v in seqs.items() if t < len(v) and v[t] is not None} for t in range(T)]
    if isinstance(labels_per_person_over_time, Sequence) and not isinstance(labels_per_person_over_time, str):
        frames = list(labels_per_person_over_time)
        for t, f in enumerate(frames):
            if not isinstance(f, Mapping):
                raise ValueError(f"identify_operators: frame {t} must map person id -> label, got {type(f).__name__}")
        return frames
    raise ValueError("identify_operators: expected a sequence of {person_id: label} frames or a mapping "
                     f"person_id -> labels, got {type(labels_per_person_over_time).__name__}")


def identify_operators(labels_per_person_over_time, n_operators: int) -> set:
    """Person ids that become operators: the first ``n_operators`` people seen in T-Pose (§3.4).

    ``labels_per_person_over_time``: either a sequence of frames, each a mapping ``person_id -> label``, or a
    mapping ``person_id -> sequence of labels`` (one per frame; ``None`` where the person is absent). A label
    is an action name or an index into ``ACTIONS`` (``-1`` = unknown). Rules: frames are scanned in order; a
    person's first T-Pose makes them an operator while fewer than ``n_operators`` are set (a T-pose is valid
    once: an operator stays one, and once the quota is full every later T-pose is ignored). Several new
    T-posers in one frame than free places: the lowest ids (sorted order) win.
    """
    if int(n_operators) != n_operators or n_operators < 0:
        raise ValueError(f"identify_operators: n_operators must be an integer >= 0, got {n_operators!r}")
    n_operators = int(n_operators)
    frames = _frames_of(labels_per_person_over_time)
    ops: set = set()
    for f in frames:
        if len(ops) >= n_operators:
            break
        new = [pid for pid, lab in f.items() if _label_name(lab) == "T-Pose" and pid not in ops]
        for pid in sorted(new, key=lambda p: (str(type(p)), p)):
            if len(ops) < n_operators:
                ops.add(pid)
    return ops
