"""Shared command-line behaviour: bad input ends with one clear line, not a traceback."""

from __future__ import annotations

import functools
import os
import sys

from omegaconf import DictConfig, OmegaConf
from omegaconf.errors import MissingMandatoryValue, OmegaConfBaseException

# OmegaConf's errors (a missing mandatory value such as ``ckpt=???``, an interpolation to a missing key)
# are what a user typed or left out, not bugs: one line too.
USER_ERRORS = (ValueError, FileNotFoundError, KeyError, OmegaConfBaseException)

_TYPE_NAMES = {int: "a whole number", float: "a number", str: "a string", bool: "true or false", type(None): "null"}


def _matches(value, types) -> bool:
    types = types if isinstance(types, tuple) else (types,)
    if isinstance(value, bool):
        return bool in types
    if float in types and isinstance(value, int):
        return True
    return isinstance(value, types)


def check_config_types(cfg: DictConfig, types: dict) -> None:
    """One ValueError naming the first key of ``types`` (dotted, e.g. ``trainer.max_steps``) whose value in
    ``cfg`` is not of its type(s): ``seed=abc`` fails before any data is loaded, naming ``seed``. Keys absent
    from ``cfg`` are skipped; a missing mandatory value raises OmegaConf's error (a user error too)."""
    absent = object()
    for key, want in types.items():
        value = OmegaConf.select(cfg, key, default=absent, throw_on_missing=True)
        if value is absent:
            continue
        if not _matches(value, want):
            wants = want if isinstance(want, tuple) else (want,)
            expected = " or ".join(_TYPE_NAMES.get(t, t.__name__) for t in wants)
            raise ValueError(f"{key}={value!r}: expected {expected}")


def _message(e: BaseException) -> str:
    if isinstance(e, MissingMandatoryValue):
        key = getattr(e, "full_key", None) or "a key"
        return f"{key} is required and was not given (add {key}=... to the command line)"
    if isinstance(e, OmegaConfBaseException):
        return str(e).splitlines()[0]
    return str(e.args[0] if isinstance(e, KeyError) and e.args else e)


def user_errors(prog: str):
    """Decorator: turn a user-input error raised by ``fn`` into ``prog: error: <message>`` and exit code 2.

    ``HRIML_DEBUG=1`` re-raises, for a full traceback.
    """

    def wrap(fn):
        @functools.wraps(fn)
        def inner(*args, **kwargs):
            try:
                return fn(*args, **kwargs)
            except USER_ERRORS as e:
                if os.environ.get("HRIML_DEBUG"):
                    raise
                print(f"{prog}: error: {_message(e)}", file=sys.stderr, flush=True)
                sys.exit(2)

        return inner

    return wrap
