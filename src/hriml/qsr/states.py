"""QTC state encoding shared by the QTC chains (``qsr.qtc``) and the QTC HMMs (``qsr.hmm``).

A QTC state is a tuple of symbols, each -1, 0 or +1, written ``-``, ``0``, ``+`` (seed 003 §II-C, Fig. 4):
QTC_B has 2 symbols ``(a, b)``, QTC_C (the seed's QTC_C21) 4 symbols ``(a, b, c, d)``:
  a: k moves towards (-) / away from (+) l, or is stable (0) with respect to its last position
  b: the same for l with respect to k
  c: k moves to the left (-) / right (+) of the line k-l, or along it (0)
  d: the same for l
The strings follow the STRANDS QSR library: symbols joined by commas, ``'-,0,+,0'``.

Index convention (used by the HMMs and their ONNX export): a state's index is its symbols read as a
base-3 number with digit ``symbol + 1``, first symbol most significant, so QTC_C ``(-,-,-,-)`` is 0,
``(0,0,0,0)`` is 40 and ``(+,+,+,+)`` is 80; QTC_B ``(-,-)`` is 0 and ``(+,+)`` is 8.
"""

from __future__ import annotations

import itertools

import numpy as np

SYMBOLS = {-1: "-", 0: "0", 1: "+"}
_PARSE = {"-": -1, "0": 0, "+": 1}
N_SYMBOLS = {"qtcb": 2, "qtcc": 4}


def n_states(n_symbols: int) -> int:
    """Number of states of a QTC variant with ``n_symbols`` symbols (QTC_B: 9, QTC_C: 81)."""
    return 3**n_symbols


def all_states(n_symbols: int) -> np.ndarray:
    """Every state as an ``(3**n, n)`` int8 array, row ``i`` being the state of index ``i``."""
    return np.array(list(itertools.product((-1, 0, 1), repeat=n_symbols)), dtype=np.int8)


def state_index(states: np.ndarray) -> np.ndarray:
    """Index of each state; ``states`` is ``(..., n)`` with symbols in {-1, 0, 1}."""
    s = np.asarray(states)
    if s.ndim == 0 or s.shape[-1] < 1:
        raise ValueError(f"QTC states: expected an array of shape (..., n_symbols), got shape {s.shape}")
    if s.size and not np.isin(s, (-1, 0, 1)).all():
        raise ValueError("QTC states: every symbol must be -1, 0 or +1")
    n = s.shape[-1]
    weights = 3 ** np.arange(n - 1, -1, -1)
    return ((s.astype(np.int64) + 1) * weights).sum(axis=-1)


def index_state(index: np.ndarray | int, n_symbols: int) -> np.ndarray:
    """Inverse of :func:`state_index`: ``(..., n_symbols)`` int8 symbols."""
    idx = np.asarray(index, dtype=np.int64)
    if idx.size and ((idx < 0) | (idx >= 3**n_symbols)).any():
        raise ValueError(f"QTC state index: expected 0 .. {3**n_symbols - 1} for {n_symbols} symbols")
    digits = (idx[..., None] // 3 ** np.arange(n_symbols - 1, -1, -1)) % 3
    return (digits - 1).astype(np.int8)


def state_string(state) -> str:
    """``(-1, 0, 1, 0)`` -> ``'-,0,+,0'`` (the STRANDS QSR library's notation)."""
    return ",".join(SYMBOLS[int(v)] for v in state)


def parse_state(text: str) -> np.ndarray:
    """``'-,0,+,0'`` (or ``'-0+0'``) -> ``int8`` symbols; a clear error for anything else."""
    chars = [c for c in str(text).replace(",", "").replace(" ", "")]
    if not chars or any(c not in _PARSE for c in chars):
        raise ValueError(f"QTC state {text!r}: expected symbols '-', '0', '+' (e.g. '-,0,+,0')")
    return np.array([_PARSE[c] for c in chars], dtype=np.int8)
