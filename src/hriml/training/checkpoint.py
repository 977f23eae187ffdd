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

__all__ = ["load_checkpoint", "load_forecast_module", "init_from_checkpoint"]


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


# settings a fine-tuned model must share with the checkpoint its weights come from (the network's own
# settings must give the same weights; training-only ones such as dropout may differ)
_SAME = ("layout", "t_in", "t_out", "canonicalize")
_TRAINING_ONLY_NET_KEYS = ("dropout",)


def init_from_checkpoint(module: ForecastModule, path: str | Path) -> ForecastModule:
    """Start ``module`` from the weights (and body-frame scale) of the forecaster checkpoint at ``path``:
    fine-tuning, e.g. a synthetic-pretrained model on real data (``hriml-train data=cmu init_from=<best.ckpt>``).
    The optimiser and step count start afresh. The checkpoint must describe the same network (up to its
    dropout), layout and window: one ValueError naming every setting that differs."""
    source = load_forecast_module(path)
    mine, theirs = dict(module.hparams), dict(source.hparams)
    differ = [(k, mine.get(k), theirs.get(k)) for k in _SAME if mine.get(k) != theirs.get(k)]
    net_a, net_b = dict(mine.get("net") or {}), dict(theirs.get("net") or {})
    differ += [(f"net.{k}", net_a.get(k), net_b.get(k)) for k in sorted(set(net_a) | set(net_b))
               if k not in _TRAINING_ONLY_NET_KEYS and net_a.get(k) != net_b.get(k)]
    if differ:
        detail = "; ".join(f"{k}: this run {a!r}, checkpoint {b!r}" for k, a, b in differ)
        raise ValueError(f"init_from={path}: the checkpoint is another model ({detail})")
    module.load_state_dict(source.state_dict())
    module.hparams["scale"] = theirs["scale"]  # the body-frame scale came with the weights (a buffer)
    return module
