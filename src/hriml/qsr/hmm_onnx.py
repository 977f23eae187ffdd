"""ONNX export of a whole QTC HMM classifier's forward algorithm, and an ONNX Runtime wrapper.

Hand-written: the forward recursion (seed 003 §II-C; the HMM layout of ``hriml.qsr.hmm``, after the STRANDS
QSR library) as a small ``torch.nn.Module`` holding the stacked log start / transition / emission matrices
of every model, scripted with ``torch.jit.script`` so that the loop over time becomes one ONNX ``Loop``
node (``torch.onnx.export(..., dynamo=False)``, opset 17).

Graph interface::

    inputs   states   int64 (B, T)   QTC state indices 0 .. 80 (hriml.qsr.states); entries at t >= length
                                     are ignored (pad with any value in 0 .. 80, e.g. 0)
             lengths  int64 (B,)     chain lengths, 1 .. T
    output   log_likelihood  (B, n_models)  log P(start, chain, end) under each model, in metadata
                                            ``hriml.labels`` order; -inf for an impossible chain

The start and end symbols are added inside the graph. Structural zeros of the matrices are stored as
-1e30 (ORT's ReduceLogSumExp returns NaN on an all -inf row) and an output below -5e29 is mapped back to
-inf. Arithmetic is float64 by default (parity with NumPy to ~1e-9); ``dtype="float32"`` is smaller and
faster, with errors growing with chain length and with how unlikely a chain is.

Parity (checked by :func:`export_classifier` before anything is written): on chains sampled from every
model and on random chains (batch sizes 1, 3, 8; lengths 1 .. 120), ``|ll_onnx - ll_numpy| <= atol + rtol *
|ll_numpy|`` with ``atol = 1e-6, rtol = 1e-9`` (float64) or ``atol = 1e-3, rtol = 1e-5`` (float32).
Metadata props: ``hriml.kind = "qtc_hmm"``, ``hriml.labels`` (JSON), ``hriml.n_states``, ``hriml.n_qtc``,
``hriml.dtype``, ``hriml.tolerance`` (JSON atol/rtol), ``hriml.parity_max_abs_error``,
``hriml.parity_max_rel_error``, ``hriml.inputs``.
"""

from __future__ import annotations

import io
import json
import warnings
from collections.abc import Iterable, Sequence
from pathlib import Path

import numpy as np

from hriml import kinds
from hriml.files import atomic_write
from hriml.onnx_sessions import open_session
from hriml.qsr.hmm import QTCClassifier, chain_to_indices

__all__ = ["OnnxParityError", "OnnxQTCClassifier", "export_classifier", "pad_chains"]

KIND = kinds.QTC_HMM
NEG = -1e30
TOLERANCES = {"float64": (1e-6, 1e-9), "float32": (1e-3, 1e-5)}


class OnnxParityError(ValueError):
    """ONNX Runtime and NumPy log-likelihoods differ beyond the stated tolerance."""


def pad_chains(chains: Sequence, n_symbols: int = 4) -> tuple[np.ndarray, np.ndarray]:
    """Chains -> ``(states int64 (B, T) padded with 0, lengths int64 (B,))``; a clear error on bad input."""
    idx = [chain_to_indices(c, n_symbols) for c in chains]
    if not idx:
        raise ValueError("QTC ONNX: no chains given")
    lengths = np.array([len(i) for i in idx], dtype=np.int64)
    states = np.zeros((len(idx), int(lengths.max())), dtype=np.int64)
    for row, i in zip(states, idx):
        row[: len(i)] = i
    return states, lengths


def _build_module(classifier: QTCClassifier, dtype: str):
    import torch  # export only: the ONNX twin runs without torch

    class ForwardLogLikelihood(torch.nn.Module):
        """Stacked forward algorithm: ``(states (B, T), lengths (B,)) -> (B, n_models)``."""

        def __init__(self, log_start, log_trans, log_emit):
            super().__init__()
            self.register_buffer("log_start", log_start)  # (M, K)
            self.register_buffer("log_trans", log_trans)  # (M, K, K)
            self.register_buffer("log_emit", log_emit)  # (M, K, K) state x symbol

        def forward(self, states: torch.Tensor, lengths: torch.Tensor) -> torch.Tensor:
            b = states.shape[0]
            n_time = states.shape[1]
            k = self.log_trans.shape[1]
            alpha = (self.log_start + self.log_emit[:, :, 0]).unsqueeze(0).expand(b, -1, -1)
            trans = self.log_trans.unsqueeze(0)
            for t in range(n_time):
                emit = self.log_emit.index_select(2, states[:, t] + 1).permute(2, 0, 1)
                step = torch.logsumexp(alpha.unsqueeze(3) + trans, dim=2) + emit
                alpha = torch.where((lengths > t).view(b, 1, 1), step, alpha)
            final = torch.logsumexp(alpha.unsqueeze(3) + trans, dim=2) + self.log_emit[:, :, k - 1].unsqueeze(0)
            out = torch.logsumexp(final, dim=2)
            return torch.where(out < -5e29, torch.full_like(out, float("-inf")), out)

    def stack(name):
        arr = np.stack([getattr(m, name) for m in classifier.models.values()])
        with np.errstate(divide="ignore"):
            log = np.log(arr)
        return torch.from_numpy(np.where(np.isfinite(log), log, NEG).astype(dtype))

    return ForwardLogLikelihood(stack("startprob"), stack("transmat"), stack("emissionprob"))


def _parity_chains(classifier: QTCClassifier, rng: np.random.Generator) -> list[list[np.ndarray]]:
    """Batches of test chains: sampled from each model's transitions, and uniformly random states."""
    models = list(classifier.models.values())
    n_qtc = models[0].n_qtc
    batches = []
    for batch, length in ((1, 1), (3, 7), (8, 40), (3, 120)):
        chains = []
        for j in range(batch):
            n = int(rng.integers(1, length + 1)) if j else length
            if j % 2:
                chains.append(rng.integers(0, n_qtc, size=n))
                continue
            a = models[j % len(models)].transmat[1 : n_qtc + 1, 1 : n_qtc + 1]
            p = a / a.sum(axis=1, keepdims=True)
            s = [int(rng.integers(0, n_qtc))]
            for _ in range(n - 1):
                s.append(int(rng.choice(n_qtc, p=p[s[-1]])))
            chains.append(np.array(s))
        batches.append(chains)
    return batches


def export_classifier(classifier: QTCClassifier, path: str | Path, dtype: str = "float64",
                      seed: int = 0) -> Path:
    """Export ``classifier`` to one ONNX file; raise :class:`OnnxParityError` if ORT disagrees with NumPy."""
    import onnx  # export only
    import onnxruntime as ort  # optional: only where the ONNX twin runs
    import torch  # export only: the ONNX twin runs without torch

    if dtype not in TOLERANCES:
        raise ValueError(f"QTC ONNX: dtype must be one of {sorted(TOLERANCES)}, got {dtype!r}")
    if not classifier.models:
        raise ValueError("QTC ONNX: the classifier has no models (fit it first)")
    n_symbols = next(iter(classifier.models.values())).params.n_symbols
    module = torch.jit.script(_build_module(classifier, dtype))
    example = pad_chains([np.array([0, 1, 0])], n_symbols)
    buf = io.BytesIO()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        torch.onnx.export(
            module, tuple(torch.from_numpy(a) for a in example), buf, dynamo=False, opset_version=17,
            input_names=["states", "lengths"], output_names=["log_likelihood"],
            dynamic_axes={"states": {0: "batch", 1: "time"}, "lengths": {0: "batch"},
                          "log_likelihood": {0: "batch"}},
        )
    model = onnx.load_from_string(buf.getvalue())
    session = ort.InferenceSession(model.SerializeToString(), providers=["CPUExecutionProvider"])
    atol, rtol = TOLERANCES[dtype]
    max_abs = max_rel = 0.0
    for chains in _parity_chains(classifier, np.random.default_rng(seed)):
        ref = classifier.log_likelihood_matrix(chains)
        states, lengths = pad_chains(chains, n_symbols)
        got = session.run(None, {"states": states, "lengths": lengths})[0].astype(np.float64)
        both_inf = np.isneginf(ref) & np.isneginf(got)
        ref_finite = np.where(both_inf, 0.0, ref)
        with np.errstate(invalid="ignore"):
            err = np.where(both_inf, 0.0, np.abs(got - ref))
        err = np.where(np.isnan(err), np.inf, err)
        max_abs = max(max_abs, float(err.max()))
        max_rel = max(max_rel, float((err / np.maximum(np.abs(ref_finite), 1.0)).max()))
        bad = err > atol + rtol * np.abs(ref_finite)
        if bad.any():
            raise OnnxParityError(
                f"QTC ONNX export ({dtype}): ONNX Runtime differs from NumPy by up to {float(err.max()):.3g} "
                f"on batch {len(chains)} x length {states.shape[1]}, beyond atol {atol} + rtol {rtol} * |ll|"
            )
    meta = {
        "hriml.kind": KIND,
        "hriml.labels": json.dumps(classifier.labels),
        "hriml.n_states": str(next(iter(classifier.models.values())).n_states),
        "hriml.n_qtc": str(next(iter(classifier.models.values())).n_qtc),
        "hriml.dtype": dtype,
        "hriml.tolerance": json.dumps({"atol": atol, "rtol": rtol}),
        "hriml.parity_max_abs_error": repr(max_abs),
        "hriml.parity_max_rel_error": repr(max_rel),
        "hriml.inputs": "states int64 (B,T) QTC indices 0..80 padded, lengths int64 (B,)",
    }
    for key, value in meta.items():
        prop = model.metadata_props.add()
        prop.key, prop.value = key, value
    onnx.checker.check_model(model)
    data = model.SerializeToString()
    atomic_write(path, lambda tmp: Path(tmp).write_bytes(data))
    return Path(path)


class OnnxQTCClassifier:
    """ONNX Runtime twin of :class:`hriml.qsr.hmm.QTCClassifier` from a file of :func:`export_classifier`, on
    ``providers`` (``None``: the CPU; :func:`hriml.onnx_sessions.check_providers`) with ``threads`` intra-op
    threads (``None``: ORT's default)."""

    def __init__(self, path: str | Path, providers=None, threads: int | None = None):
        path = Path(path)
        if not path.is_file():
            raise FileNotFoundError(f"QTC ONNX file {path}: not found")
        self.session = open_session(path, threads, providers, "QTC HMM ONNX model")
        meta = self.session.get_modelmeta().custom_metadata_map
        if meta.get("hriml.kind") != KIND:
            raise ValueError(f"QTC ONNX file {path}: hriml.kind is {meta.get('hriml.kind')!r}, expected {KIND!r}")
        self.metadata = dict(meta)
        self.labels = json.loads(meta["hriml.labels"])
        self.n_symbols = 2 if meta.get("hriml.n_qtc") == "9" else 4

    def log_likelihoods(self, chains: Iterable) -> np.ndarray:
        """``float64 (N, n_labels)`` log-likelihoods, columns in :attr:`labels` order."""
        states, lengths = pad_chains(list(chains), self.n_symbols)
        out = self.session.run(None, {"states": states, "lengths": lengths})[0]
        return out.astype(np.float64)

    def predict(self, chains: Iterable) -> list:
        ll = self.log_likelihoods(chains)
        return [self.labels[i] for i in np.argmax(ll, axis=1)]
