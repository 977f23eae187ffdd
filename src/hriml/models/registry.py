"""The forecasting networks hriml builds from a config or a checkpoint, and nothing else.

A checkpoint's ``hyper_parameters.net`` is a ``_target_`` dict written by ``hriml-train``; instantiating it
with Hydra would let a file choose which Python callable runs (``weights_only=True`` covers the tensors,
not the constructor). :func:`build_forecast_net` builds only a class registered here, from plain keyword
values (numbers, strings, booleans, lists of them), and refuses anything else with one clear error. A user's
own network joins with :func:`register_forecast_net`.
"""

from __future__ import annotations

import inspect
from typing import Any

from torch import nn

from hriml.models.seq2seq import Seq2SeqForecaster
from hriml.models.simlpe import SiMLPe

__all__ = ["FORECAST_NETS", "register_forecast_net", "build_forecast_net"]

FORECAST_NETS: dict[str, type[nn.Module]] = {"hriml.models.seq2seq.Seq2SeqForecaster": Seq2SeqForecaster,
                                              "hriml.models.simlpe.SiMLPe": SiMLPe}

# settings the data gives (ForecastModule passes them) that a network takes only if its constructor names them:
# siMLPe's DCT is sized by t_in, a recurrent network reads any length
OPTIONAL_EXTRAS = ("t_in",)

_PLAIN = (bool, int, float, str, type(None))


def register_forecast_net(cls: type[nn.Module]) -> type[nn.Module]:
    """Allow ``cls`` (an ``nn.Module`` taking ``n_features`` and ``t_out``) as a ``net._target_``; returns it."""
    if not (isinstance(cls, type) and issubclass(cls, nn.Module)):
        raise ValueError(f"register_forecast_net: expected an nn.Module class, got {cls!r}")
    FORECAST_NETS[f"{cls.__module__}.{cls.__qualname__}"] = cls
    return cls


def _plain(value: Any) -> bool:
    if isinstance(value, (list, tuple)):
        return all(_plain(v) for v in value)
    return isinstance(value, _PLAIN)


def _takes(cls: type, name: str) -> bool:
    params = inspect.signature(cls.__init__).parameters
    return name in params or any(p.kind is inspect.Parameter.VAR_KEYWORD for p in params.values())


def build_forecast_net(spec: dict, what: str = "model.net", **extra) -> nn.Module:
    """The registered network ``spec["_target_"]`` built with ``spec``'s other keys and ``extra``.

    ``extra`` keys of :data:`OPTIONAL_EXTRAS` (``t_in``) are passed only to a class whose constructor takes them.
    A key both in ``spec`` and ``extra`` (set by the data, e.g. ``t_in``) is refused.

    Refused with ``ValueError`` naming ``what``: a target that is not registered, and any value that is not a
    plain number, string, boolean or list of them (a nested ``_target_`` dict included).
    """
    if not isinstance(spec, dict) or "_target_" not in spec:
        raise ValueError(f"{what}: expected a dict with a _target_ naming a forecasting network, got {spec!r:.200}")
    target = spec["_target_"]
    if target not in FORECAST_NETS:
        raise ValueError(f"{what}._target_={target!r}: not a forecasting network hriml builds; expected one of "
                         f"{sorted(FORECAST_NETS)} "
                         "(register your own with hriml.models.registry.register_forecast_net)")
    kwargs = {k: v for k, v in spec.items() if not k.startswith("_")}
    bad = sorted(k for k, v in kwargs.items() if not _plain(v))
    if bad or set(spec) - set(kwargs) - {"_target_", "_convert_"}:
        keys = bad or sorted(set(spec) - set(kwargs) - {"_target_"})
        raise ValueError(f"{what}: keys {keys} are not plain values (numbers, strings, booleans, lists); "
                         "nothing else is built from a config or a checkpoint")
    cls = FORECAST_NETS[target]
    extra = {k: v for k, v in extra.items() if k not in OPTIONAL_EXTRAS or _takes(cls, k)}
    clash = sorted(set(kwargs) & set(extra))
    if clash:
        raise ValueError(f"{what}: keys {clash} are set by the data, not the network config; remove them from it")
    try:
        return cls(**kwargs, **extra)
    except TypeError as e:  # an unknown or missing keyword
        raise ValueError(f"{what}: {target} does not take these settings ({e})") from None
