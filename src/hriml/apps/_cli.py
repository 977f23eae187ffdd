"""Shared command-line behaviour: bad input ends with one clear line, not a traceback."""

from __future__ import annotations

import functools
import os
import sys

USER_ERRORS = (ValueError, FileNotFoundError, KeyError)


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
                msg = e.args[0] if isinstance(e, KeyError) and e.args else e
                print(f"{prog}: error: {msg}", file=sys.stderr, flush=True)
                sys.exit(2)

        return inner

    return wrap
