"""ONNX Runtime sessions for every ``.onnx`` file hriml runs (forecasters, the 3D pose CNN, the action classifier,
the QTC HMMs), on the ground floor so that every room opens them the same way.

- :func:`session_options`: ``intra_op_num_threads=threads`` (``None``: ORT's default), one inter-op thread,
  sequential execution, all graph optimisations — the settings the benchmarks state;
- :func:`check_providers`: the execution providers of a session. ``None`` is the CPU; ``"cpu"``, ``"cuda"``,
  ``"tensorrt"`` or ORT's own names (``"CUDAExecutionProvider"``); one not installed is an error listing those
  that are;
- :func:`open_session`: a session of a file or of serialised bytes, with one clear error for a file ORT cannot load.

Hand-written glue over ``onnxruntime``; ``onnxruntime`` is imported when a session is made, so modules that only
name a provider stay light.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

__all__ = ["SHORT_NAMES", "check_providers", "open_session", "session_options"]

SHORT_NAMES = {"cpu": "CPUExecutionProvider", "cuda": "CUDAExecutionProvider",
               "tensorrt": "TensorrtExecutionProvider"}


def session_options(threads: int | None = None):
    """ORT session options: ``threads`` intra-op threads (``None``: ORT's default), one inter-op thread,
    sequential execution, every graph optimisation."""
    import onnxruntime as ort  # the ONNX path only: a checkpoint or a NumPy model needs no onnxruntime

    so = ort.SessionOptions()
    if threads is not None:
        if isinstance(threads, bool) or int(threads) != threads or threads < 1:
            raise ValueError(f"threads must be an integer >= 1 or None (ORT's default), got {threads!r}")
        so.intra_op_num_threads = int(threads)
    so.inter_op_num_threads = 1
    so.execution_mode = ort.ExecutionMode.ORT_SEQUENTIAL
    so.graph_optimization_level = ort.GraphOptimizationLevel.ORT_ENABLE_ALL
    return so


def check_providers(providers: str | Sequence[str] | None = None) -> list[str]:
    """ORT's names of ``providers`` (``None``: the CPU); a provider this onnxruntime lacks is one ``ValueError``
    that names it and lists the installed ones."""
    import onnxruntime as ort  # as above

    if providers is None:
        return ["CPUExecutionProvider"]
    names = [providers] if isinstance(providers, str) else list(providers)
    if not names or not all(isinstance(n, str) for n in names):
        raise ValueError(f"providers: expected a provider name or a list of them, e.g. ['cuda', 'cpu'], "
                         f"got {providers!r}")
    full = [SHORT_NAMES.get(n.lower(), n) for n in names]
    have = ort.get_available_providers()
    missing = [n for n, f in zip(names, full) if f not in have]
    if missing:
        raise ValueError(f"providers: {', '.join(missing)} not installed in this onnxruntime "
                         f"{ort.__version__}; installed: {', '.join(have)}")
    return full


def open_session(model: str | Path | bytes, threads: int | None = None, providers=None,
                 what: str = "ONNX file"):
    """An ``onnxruntime.InferenceSession`` of ``model`` (a path or serialised bytes) with :func:`session_options`
    and :func:`check_providers`; a model ORT cannot load is a ``ValueError`` naming it."""
    import onnxruntime as ort  # as above

    options, chosen = session_options(threads), check_providers(providers)
    source = model if isinstance(model, bytes) else str(model)
    try:
        return ort.InferenceSession(source, sess_options=options, providers=chosen)
    except Exception as e:  # InvalidProtobuf, InvalidGraph, Fail, NotImplemented ... from the C++ side
        msg = str(e).strip().splitlines()[0][:300] if str(e).strip() else type(e).__name__
        name = "the given bytes" if isinstance(model, bytes) else str(model)
        raise ValueError(f"{name}: not a loadable {what} ({type(e).__name__}: {msg})") from None
