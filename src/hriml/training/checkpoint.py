"""Loading forecaster checkpoints safely (``torch.load(weights_only=True)``) with clear errors.

Checkpoints are Lightning checkpoints written by ``hriml-train``; Lightning writes them atomically (the
bytes are serialised first, then written inside an fsspec transaction that moves a temporary file into
place), so a killed run leaves its previous ``last.ckpt`` intact.

A checkpoint is data, never code: the tensors load with ``weights_only=True``, the hyper-parameters are
checked as a config's are (:class:`~hriml.training.forecast_module.ForecastModule`), and the network is built
only from hriml's registry (:func:`~hriml.models.registry.build_forecast_net`), never from whatever
``_target_`` the file names.
"""

from __future__ import annotations

import inspect
import pickle
import zipfile
from pathlib import Path

import torch

from hriml.training.forecast_module import MODEL_KIND, ForecastModule

__all__ = ["load_checkpoint", "load_forecast_module"]


def load_checkpoint(path: str | Path) -> dict:
    """The checkpoint dict at ``path``, loaded with ``weights_only=True``; clear errors for bad files."""
    p = Path(str(path)).expanduser()
    if not p.is_file():
        raise FileNotFoundError(f"ckpt={p}: no such checkpoint file")
    try:
        ckpt = torch.load(p, map_location="cpu", weights_only=True)
    # arbitrary bytes make the legacy unpickler fail in many ways (IndexError, KeyError, UnicodeDecodeError, ...)
    except (RuntimeError, pickle.UnpicklingError, zipfile.BadZipFile, EOFError, OSError, ValueError, IndexError,
            KeyError) as e:
        raise ValueError(f"ckpt={p}: not a readable PyTorch checkpoint ({type(e).__name__}: {str(e)[:200]})") from None
    if not isinstance(ckpt, dict) or "state_dict" not in ckpt:
        raise ValueError(f"ckpt={p}: not a Lightning checkpoint (no state_dict)")
    return ckpt


def load_forecast_module(path: str | Path) -> ForecastModule:
    """Rebuild the :class:`ForecastModule` saved at ``path`` in eval mode on the CPU."""
    ckpt = load_checkpoint(path)
    hp = ckpt.get("hyper_parameters") or {}
    if hp.get("kind") != MODEL_KIND:
        raise ValueError(
            f"ckpt={path}: expected an hriml pose-forecaster checkpoint (kind {MODEL_KIND!r}), "
            f"found kind {hp.get('kind')!r}"
        )
    hp = {k: v for k, v in hp.items() if k != "kind"}
    unknown = sorted(set(hp) - set(inspect.signature(ForecastModule.__init__).parameters))
    if unknown:
        raise ValueError(f"ckpt={path}: hyper_parameters {unknown} are not settings of an hriml forecaster")
    try:
        module = ForecastModule(**hp)
    except (ValueError, KeyError, TypeError) as e:  # TypeError: a required setting is missing
        msg = e.args[0] if isinstance(e, KeyError) and e.args else e
        raise ValueError(f"ckpt={path}: bad hyper_parameters: {msg}") from None
    try:
        module.load_state_dict(ckpt["state_dict"])
    except RuntimeError as e:
        raise ValueError(f"ckpt={path}: weights do not fit the model its config describes ({str(e)[:300]})") from None
    return module.eval()
