"""``fd1_silenced()``: route file descriptor 1 to ``/dev/null`` for a block.

OSQP's C code prints polishing notes straight to fd 1 even with ``verbose=False``, past ``sys.stdout``, so
redirecting Python's stream does not silence it. Hand-written: ``contextlib.redirect_stdout`` works on the
Python object only.
"""

from __future__ import annotations

import os
import sys
from collections.abc import Iterator
from contextlib import contextmanager

__all__ = ["fd1_silenced"]


@contextmanager
def fd1_silenced() -> Iterator[None]:
    """Inside the block, whatever C code writes to fd 1 is discarded; fd 1 is restored after it, also on error."""
    sys.stdout.flush()
    saved = os.dup(1)
    null = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(null, 1)
        yield
    finally:
        sys.stdout.flush()
        os.dup2(saved, 1)
        os.close(saved)
        os.close(null)
