"""Shared command-line behaviour: bad input ends with one clear line, not a traceback."""

from __future__ import annotations

import functools
import os
import sys
from pathlib import Path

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


CONF = Path(__file__).resolve().parent.parent / "conf"


def config_groups(conf: Path = CONF) -> dict[str, list[str]]:
    """``group -> options`` of the packaged configs, read from the folder (``data: [bvh, cmu, ...]``,
    ``hydra/launcher: [...]``), without composing anything."""
    groups: dict[str, list[str]] = {}
    for f in sorted(conf.rglob("*.yaml")):
        group = f.parent.relative_to(conf).as_posix()
        if group != ".":
            groups.setdefault(group, []).append(f.stem)
    return groups


def fast_help(prog: str, config_name: str, summary: str):
    """Decorator over a ``@hydra.main`` function: ``--help`` / ``-h`` prints ``summary``, the config groups and
    their options (:func:`config_groups`) and the primary config file, in well under a second. Hydra's own help
    composes every option of every group first (seconds); ``HRIML_HYDRA_HELP=1`` (or ``--hydra-help``) gets it."""

    def wrap(fn):
        @functools.wraps(fn)
        def inner(*args, **kwargs):
            argv = sys.argv[1:]
            if ("--help" in argv or "-h" in argv) and not os.environ.get("HRIML_HYDRA_HELP"):
                print(help_text(prog, config_name, summary))
                sys.exit(0)
            return fn(*args, **kwargs)

        return inner

    return wrap


def help_text(prog: str, config_name: str, summary: str) -> str:
    """The text :func:`fast_help` prints."""
    groups = "\n".join(f"  {g}: {', '.join(opts)}" for g, opts in config_groups().items())
    primary = (CONF / f"{config_name}.yaml").read_text().rstrip()
    return (f"{prog}: {summary}\n\nusage: {prog} [key=value ...] [group=option ...] [-m for a sweep]\n\n"
            f"Config groups (group=option):\n{groups}\n\n"
            f"Primary config (conf/{config_name}.yaml; {prog} --cfg job prints the composed one):\n{primary}\n\n"
            f"HRIML_HYDRA_HELP=1 {prog} --help: Hydra's own help (composes every option: slow)")
