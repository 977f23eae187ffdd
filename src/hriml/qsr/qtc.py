"""QTC state chains of two agents moving in a plane (seed 003 §II-C, Fig. 4).

The Qualitative Trajectory Calculus describes the relative motion of two agents k and l between two
consecutive frames by a tuple of symbols in {-1, 0, +1} (encoding in :mod:`hriml.qsr.states`):

* QTC_B (``"qtcb"``, 2 symbols): k moves towards (-) / away from (+) l's previous position, or neither (0);
  then the same for l with respect to k.
* QTC_C (``"qtcc"``, the seed's QTC_C21, 4 symbols): QTC_B's two symbols, then k moves to the left (-) /
  right (+) of the directed line from k to l, or along it (0); then the same for l on the line from l to k.
* QTC_BC (``"qtcbc"``): a QTC_B state while the agents are farther apart than ``distance_threshold``
  (measured at the later frame of the step), a QTC_C state otherwise.

Symbols follow the "double cross" of the STRANDS QSR library: with ``e = other_prev - self_prev`` and
``m = self_now - self_prev``, the distance symbol is ``-sign(m . e)`` and the side symbol is
``sign(m x e)`` (``m_x e_y - m_y e_x``), each set to 0 unless the move's distance from the respective
line of the cross (``|m . e| / |e|`` or ``|m x e| / |e|``) exceeds ``quantisation_threshold``.
When the two agents stood at the same point at the earlier frame (``e = 0``) the cross is undefined;
every symbol of that step is then 0, which is what the STRANDS library produces (it divides 0 by 0 and
compares the NaN).

After the raw chain (one state per consecutive pair of frames, stamped with the later frame's time) come,
in this order and as in STRANDS: ``collapse`` (drop a state equal to the one before it) and ``validate``
(between two consecutive states that break the conceptual neighbourhood, insert one intermediate state:
the later state with every symbol that jumps between - and + set to 0, and with every pair of symbols
that swaps which of the two is non-zero set to 0 -- e.g. ``-,0`` -> ``0,-`` goes through ``0,0``).

Written by hand because the STRANDS QSR library (strands-project/strands_qsr_lib, MIT; ROS and
Python-2 era, not on PyPI) cannot be installed here; its ``qsr_qtc_*_simplified`` makers are the reference
these semantics follow, and ``tests/test_qtc.py`` compares :func:`reference_trace` with its expected
outputs (``tests/data/qtc_reference/``) line for line. Everything is vectorised in NumPy, including the
insertion of intermediate states; ``hriml-bench qtc`` (:mod:`hriml.bench.qtc`) times 10,000-step chains.

Still agents: one known difference from STRANDS. The library builds the double cross from end points of
rotated and translated construction lines and tests the new positions against them; the rounding of that
construction (about 1e-16 m) does not vanish for an agent that stays exactly where it was, and with a
quantisation threshold of 0 such an agent gets a ``+`` or ``-`` distance or side symbol at random (for about a
quarter of the symbols of a still agent beside a random walk). Here the products are taken from the positions
directly, so it gets 0, which is what the calculus means (real walkers stand still: ETH's annotations repeat a
position 1,535 times). The 24 reference files do not show the difference (their positions are whole numbers).
``strands_arithmetic=True`` reproduces the library's arithmetic, rounding included (its determinant through
``numpy.linalg.det``, so on the same NumPy and LAPACK), for users who compare chains with a STRANDS pipeline.
With a quantisation threshold above the rounding (1e-9 m is enough) the two agree but for a move that lies
within a rounding error of the threshold itself.
"""

from __future__ import annotations

import csv
import math
import numbers
from dataclasses import dataclass

import numpy as np

from hriml.qsr.states import SYMBOLS, state_index

VARIANTS = ("qtcb", "qtcc", "qtcbc")
QSR_NAMES = {"qtcbs": "qtcb", "qtccs": "qtcc", "qtcbcs": "qtcbc"}
"""STRANDS QSR names -> variants of :func:`qtc_states`."""

# Symbol pairs checked, in this order, for a swap of the non-zero symbol (the STRANDS order).
_PAIRS = ((0, 1), (0, 2), (0, 3), (1, 2), (1, 3), (2, 3))


@dataclass(frozen=True)
class QTCChain:
    """A QTC state chain.

    ``states`` is int8 ``(N, 2)`` for ``"qtcb"`` and ``(N, 4)`` for ``"qtcc"`` and ``"qtcbc"``; in a
    ``"qtcbc"`` chain the steps with ``is_b`` True are QTC_B states whose last two columns are 0 and carry
    no meaning. ``is_b`` is all True for ``"qtcb"`` and all False for ``"qtcc"``. ``timestamps`` (float
    ``(N,)``, non-decreasing) stamp each state with the later frame of its step; a collapsed run keeps the
    time of its first state and an intermediate state inserted by ``validate`` (``inserted`` True) takes
    the time of the state it leads into.
    """

    states: np.ndarray
    timestamps: np.ndarray
    variant: str
    is_b: np.ndarray
    inserted: np.ndarray

    def __len__(self) -> int:
        return int(self.states.shape[0])

    def strings(self) -> list[str]:
        """The states in STRANDS notation, ``'-,0,+,0'``; QTC_B steps as ``'-,0'``."""
        rows = self.states.tolist()
        return [
            ",".join(SYMBOLS[v] for v in (row[:2] if b else row)) for row, b in zip(rows, self.is_b.tolist())
        ]

    def indices(self) -> np.ndarray:
        """State indices (:func:`hriml.qsr.states.state_index`), int64 ``(N,)``.

        ``"qtcb"``: 0..8, ``"qtcc"``: 0..80. ``"qtcbc"``: a QTC_C step has its QTC_C index 0..80 and a QTC_B
        step 81 + its QTC_B index, so 81..89 (90 states in all).
        """
        if self.variant != "qtcbc":
            return state_index(self.states)
        return np.where(self.is_b, 81 + state_index(self.states[:, :2]), state_index(self.states))


def _positions(name: str, value) -> np.ndarray:
    a = np.asarray(value, dtype=float)
    if a.ndim != 2 or a.shape[1] != 2:
        raise ValueError(f"qtc_states: {name} must have shape (T, 2) (x, y per timestamp), got shape {a.shape}")
    if not np.isfinite(a).all():
        raise ValueError(f"qtc_states: {name} must be finite, got NaN or inf positions")
    return a


def _threshold(where: str, name: str, value) -> float:
    """``value`` as a float, which must be a finite real number >= 0 (a 0-d numeric array counts as one).

    Hand-written rather than ``np.isfinite(value)``, which raises TypeError on a string or None and takes
    True for a number: a string, bool, None, NaN, inf, negative or an array raises one ValueError naming
    ``name``."""
    if isinstance(value, np.ndarray) and value.ndim == 0 and value.dtype.kind in "iuf":
        value = value.item()
    ok = isinstance(value, numbers.Real) and not isinstance(value, (bool, np.bool_))
    if not ok or not math.isfinite(value) or value < 0:
        raise ValueError(f"{where}: {name} must be a finite number >= 0 (metres), got {value!r}")
    return float(value)


def _check_inputs(k_in, l_in, variant, quantisation_threshold, distance_threshold, timestamps):
    if variant not in VARIANTS:
        raise ValueError(f"qtc_states: variant must be one of {VARIANTS}, got {variant!r}")
    k = _positions("k", k_in)
    lp = _positions("l", l_in)
    if k.shape[0] != lp.shape[0]:
        raise ValueError(f"qtc_states: k and l must have the same length, got {k.shape[0]} and {lp.shape[0]}")
    if k.shape[0] < 2:
        raise ValueError(f"qtc_states: k and l need at least 2 timestamps, got {k.shape[0]}")
    q = _threshold("qtc_states", "quantisation_threshold", quantisation_threshold)
    dist = _threshold("qtc_states", "distance_threshold", distance_threshold)
    if timestamps is None:
        t = np.arange(k.shape[0], dtype=float)
    else:
        t = np.asarray(timestamps, dtype=float)
        if t.shape != (k.shape[0],):
            raise ValueError(f"qtc_states: timestamps must have shape ({k.shape[0]},) like k and l, got {t.shape}")
        if not np.isfinite(t).all():
            raise ValueError("qtc_states: timestamps must be finite")
        if not (np.diff(t) > 0).all():
            raise ValueError("qtc_states: timestamps must be strictly increasing (no zero or negative time step)")
    return k, lp, t, q, dist


def _raw_states(k: np.ndarray, lp: np.ndarray, q: float) -> np.ndarray:
    """QTC_C symbols ``(T - 1, 4)`` int8 of each step, from the double cross at the earlier frame."""
    e = lp[:-1] - k[:-1]  # k's previous position -> l's previous position
    dk = k[1:] - k[:-1]
    dl = lp[1:] - lp[:-1]
    norm = np.hypot(e[:, 0], e[:, 1])
    norm[norm == 0] = 1.0  # e = 0 gives dot = cross = 0, so symbol 0 (STRANDS: 0/0 -> NaN -> 0)
    # columns: k towards/away, l towards/away, k side, l side (l's line runs from l to k: e -> -e)
    dot = np.stack([dk[:, 0] * e[:, 0] + dk[:, 1] * e[:, 1], -(dl[:, 0] * e[:, 0] + dl[:, 1] * e[:, 1])], axis=1)
    cross = np.stack([dk[:, 0] * e[:, 1] - dk[:, 1] * e[:, 0], -(dl[:, 0] * e[:, 1] - dl[:, 1] * e[:, 0])], axis=1)
    values = np.concatenate([-dot, cross], axis=1)
    moved = np.abs(values) / norm[:, None] > q
    return np.where(moved, np.sign(values), 0.0).astype(np.int8)


def _side_of_line(p: np.ndarray, a: np.ndarray, b: np.ndarray, q: float) -> np.ndarray:
    """STRANDS' test of points ``p`` against the directed lines ``a -> b`` (all ``(N, 2)``), in its arithmetic:
    -1 where ``(p - a) x (b - a)`` (written out as it computes it) is > 0, +1 where < 0, each only where the
    distance ``|det[b - a; p - a]| / |b - a|`` (LAPACK's determinant, as ``numpy.linalg.det`` gives it)
    exceeds ``q``; else 0 (also where the line has no length: 0 / 0)."""
    test = (p[:, 0] - a[:, 0]) * (b[:, 1] - a[:, 1]) - (b[:, 0] - a[:, 0]) * (p[:, 1] - a[:, 1])
    u = b - a
    with np.errstate(divide="ignore", invalid="ignore"):
        dist = np.abs(np.linalg.det(np.stack([u, p - a], axis=1))) / np.sqrt(u[:, 0] * u[:, 0] + u[:, 1] * u[:, 1])
    moved = dist > q  # NaN compares False
    return np.where(moved & (test > 0), -1, np.where(moved & (test < 0), 1, 0))


def _raw_states_strands(k: np.ndarray, lp: np.ndarray, q: float) -> np.ndarray:
    """:func:`_raw_states` in the STRANDS library's arithmetic: the double cross is built as end points of
    construction lines (the line through both previous positions, extended by half their distance on each
    side; through each of them a perpendicular segment as long as their distance, made by turning and shifting
    points), and each agent's new position is tested against them. The results equal :func:`_raw_states` except where a
    quantity is exactly 0 there: the construction leaves about 1e-16 of rounding, so an agent that stays
    exactly still gets a ``+`` or ``-`` with a quantisation threshold of 0 instead of 0."""
    pk, pl, kn, ln = k[:-1], lp[:-1], k[1:], lp[1:]
    ext_k, ext_l = pk + (pk - pl) / 2, pl + (pl - pk) / 2  # the connecting line, extended
    d = pl - pk
    rot = np.column_stack([pk[:, 0] + -d[:, 1], pk[:, 1] + d[:, 0]])  # pk + d turned by +90 deg
    half = (pk - rot) / 2
    perp_k0, perp_k1 = pk + half, rot + half  # the perpendicular through pk
    perp_l0, perp_l1 = perp_k0 + d, perp_k1 + d  # ... through pl
    cols = (_side_of_line(kn, perp_k0, perp_k1, q), _side_of_line(ln, perp_l1, perp_l0, q),
            -_side_of_line(kn, ext_k, ext_l, q), -_side_of_line(ln, ext_l, ext_k, q))
    return np.stack(cols, axis=1).astype(np.int8)


def _collapse(states: np.ndarray, is_b: np.ndarray) -> np.ndarray:
    """Boolean mask of the states to keep: the first and each one that differs from the one before."""
    keep = np.ones(states.shape[0], dtype=bool)
    keep[1:] = (states[1:] != states[:-1]).any(axis=1) | (is_b[1:] != is_b[:-1])
    return keep


def _intermediates(states: np.ndarray, is_b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """For each transition ``i -> i + 1``: the intermediate state and whether one is needed."""
    prev = states[:-1].astype(np.int16)
    cur = states[1:]
    ins = cur.astype(np.int16)
    n = states.shape[1]
    # symbols 3 and 4 only count when both states are QTC_C (a QTC_B step has no side symbols)
    valid = np.ones(prev.shape, dtype=bool)
    if n == 4:
        both_c = ~(is_b[:-1] | is_b[1:])
        valid[:, 2:] = both_c[:, None]
    ins[(np.abs(prev - ins) > 1) & valid] = 0
    # a pair whose one non-zero symbol moves to the other position goes through 0 in both (STRANDS also asks
    # that the differences do not sum to 1, which always holds once the jumps above are removed)
    for j1, j2 in _PAIRS:
        if j2 >= n:
            continue
        p, s = prev[:, [j1, j2]], ins[:, [j1, j2]]
        swap = (
            (np.abs(p).sum(axis=1) == 1)
            & (np.abs(s).sum(axis=1) == 1)
            & (p != s).any(axis=1)
            & valid[:, j1]
            & valid[:, j2]
        )
        ins[swap, j1] = 0
        ins[swap, j2] = 0
    needed = (ins != cur).any(axis=1)
    return ins.astype(np.int8), needed


def qtc_states(
    k: np.ndarray,
    l: np.ndarray,  # noqa: E741 -- the agent names of the QTC literature
    variant: str = "qtcc",
    *,
    quantisation_threshold: float = 0.0,
    distance_threshold: float = 1.22,
    validate: bool = True,
    collapse: bool = True,
    timestamps: np.ndarray | None = None,
    strands_arithmetic: bool = False,
) -> QTCChain:
    """The QTC chain of agents k and l.

    :param k: ``(T, 2)`` positions of k (metres, one 2D frame common with ``l``), ``T >= 2``.
    :param l: ``(T, 2)`` positions of l at the same timestamps.
    :param variant: ``"qtcb"``, ``"qtcc"`` or ``"qtcbc"`` (module docstring).
    :param quantisation_threshold: a move must leave a line of the double cross by more than this
        (metres) to count as non-zero (STRANDS ``quantisation_factor``).
    :param distance_threshold: ``"qtcbc"`` only: QTC_B when the agents are farther apart than this.
    :param validate: insert intermediate states so that transitions respect the conceptual neighbourhood.
    :param collapse: drop each state equal to the one before it (STRANDS ``no_collapse=False``).
    :param timestamps: ``(T,)`` strictly increasing times of the frames; default ``0, 1, ..., T - 1``.
    :param strands_arithmetic: compute the symbols as the STRANDS library does, rounding included (module
        docstring, "Still agents"): for comparing chains with a STRANDS pipeline. The default gives an agent
        that stays exactly still 0 where STRANDS gives float noise a sign.
    :return: the chain; before collapse and validate it has ``T - 1`` states.
    :raises ValueError: on wrong shapes, lengths, non-finite values, non-increasing timestamps, a threshold
        that is not a finite number >= 0 (string, bool, None, NaN, negative) or an unknown variant.
    """
    kp, lp, t, q, dist = _check_inputs(k, l, variant, quantisation_threshold, distance_threshold, timestamps)
    states = (_raw_states_strands if strands_arithmetic else _raw_states)(kp, lp, q)
    stamps = t[1:]
    steps = states.shape[0]
    if variant == "qtcb":
        states = np.ascontiguousarray(states[:, :2])
        is_b = np.ones(steps, dtype=bool)
    elif variant == "qtcc":
        is_b = np.zeros(steps, dtype=bool)
    else:
        gap = lp[1:] - kp[1:]
        is_b = np.hypot(gap[:, 0], gap[:, 1]) > dist
        states[is_b, 2:] = 0
    if collapse:
        keep = _collapse(states, is_b)
        states, stamps, is_b = states[keep], stamps[keep], is_b[keep]
    inserted = np.zeros(states.shape[0], dtype=bool)
    if validate and states.shape[0] > 1:
        ins, needed = _intermediates(states, is_b)
        where = np.flatnonzero(needed) + 1  # insert before state i + 1
        states = np.insert(states, where, ins[needed], axis=0)
        stamps = np.insert(stamps, where, stamps[where])
        is_b = np.insert(is_b, where, is_b[where])
        inserted = np.insert(inserted, where, True)
    return QTCChain(states=states, timestamps=stamps, variant=variant, is_b=is_b, inserted=inserted)


def _read_two_agent_csv(csv_path) -> tuple[list[str], np.ndarray, np.ndarray]:
    """Names and positions from a STRANDS test CSV (``o1,x1,y1,...,o2,x2,y2,...``: the name column comes
    right before ``x1`` / ``x2``; other columns such as widths are ignored)."""
    with open(csv_path, newline="") as f:
        rows = list(csv.reader(f))
    header, body = rows[0], [r for r in rows[1:] if r]
    cols = {name: i for i, name in enumerate(header)}
    if not {"x1", "y1", "x2", "y2"} <= cols.keys():
        raise ValueError(f"reference_trace: {csv_path}: header must have x1, y1, x2, y2 columns, got {header}")
    names = [body[0][cols["x1"] - 1], body[0][cols["x2"] - 1]]
    pos = np.array([[float(r[cols[c]]) for c in ("x1", "y1", "x2", "y2")] for r in body])
    return names, pos[:, :2], pos[:, 2:]


def reference_trace(csv_path, qsr: str, options: dict, strands_arithmetic: bool = False) -> list[str]:
    """The STRANDS QSR-library test output for a two-agent CSV, one string per timestamp and pair.

    Strings are ``"<t>,<o1>,<o2>,{'<qsr>': '<state>'}"`` sorted by timestamp, then by ``"o1,o2"``.
    ``qsr`` is ``"qtcbs"``, ``"qtccs"`` or ``"qtcbcs"``; ``options`` take the STRANDS names and defaults:
    ``quantisation_factor`` (0.0), ``validate`` (True), ``no_collapse`` (False), ``distance_threshold``
    (1.22) and ``qsrs_for`` (a list of ordered name pairs; default both orders). Frame ``i`` (from 0) has
    timestamp ``i + 1``. States are numbered ``1, 2, ...`` along each processed chain, except with
    ``validate`` off and ``no_collapse`` on, where each carries its later frame's timestamp as a float
    (``"2.0"``), as STRANDS writes them. ``strands_arithmetic`` is :func:`qtc_states`'s.
    """
    if qsr not in QSR_NAMES:
        raise ValueError(f"reference_trace: qsr must be one of {tuple(QSR_NAMES)}, got {qsr!r}")
    known = {"quantisation_factor", "validate", "no_collapse", "distance_threshold", "qsrs_for"}
    if not set(options) <= known:
        raise ValueError(f"reference_trace: unknown options {sorted(set(options) - known)}; expected {sorted(known)}")
    quantisation = _threshold("reference_trace", "quantisation_factor", options.get("quantisation_factor") or 0.0)
    distance = _threshold("reference_trace", "distance_threshold", options.get("distance_threshold", 1.22))
    names, a, b = _read_two_agent_csv(csv_path)
    by_name = {names[0]: a, names[1]: b}
    pairs = options.get("qsrs_for") or [(names[0], names[1]), (names[1], names[0])]
    no_collapse = bool(options.get("no_collapse", False))
    validate = bool(options.get("validate", True))
    frame_times = np.arange(1, a.shape[0] + 1, dtype=float)
    rows = []
    for o1, o2 in pairs:
        chain = qtc_states(
            by_name[o1],
            by_name[o2],
            QSR_NAMES[qsr],
            quantisation_threshold=quantisation,
            distance_threshold=distance,
            validate=validate,
            collapse=not no_collapse,
            timestamps=frame_times,
            strands_arithmetic=strands_arithmetic,
        )
        float_times = no_collapse and not validate
        for i, (state, stamp) in enumerate(zip(chain.strings(), chain.timestamps.tolist())):
            key = stamp if float_times else float(i + 1)
            label = repr(stamp) if float_times else str(i + 1)
            rows.append((key, f"{o1},{o2}", f"{label},{o1},{o2},{{'{qsr}': '{state}'}}"))
    rows.sort(key=lambda r: (r[0], r[1]))
    return [r[2] for r in rows]


class OnlineQTC:
    """QTC_C states of two agents one sample at a time, as :func:`qtc_states` would give them for the whole
    history (same quantisation, collapse and validate); for online use (``hriml-replay scenario=passby_online``).

    :meth:`push` takes the agents' positions at the next sample and returns the new states (int8 ``(n, 4)``,
    ``n`` 0 to 2: nothing when collapse drops a repeat, two when validate inserts an intermediate state).
    ``strands_arithmetic`` is :func:`qtc_states`'s.
    """

    def __init__(self, quantisation_threshold: float = 0.0, validate: bool = True, collapse: bool = True,
                 strands_arithmetic: bool = False):
        self.q = _threshold("OnlineQTC", "quantisation_threshold", quantisation_threshold)
        self.validate, self.collapse = bool(validate), bool(collapse)
        self._raw = _raw_states_strands if strands_arithmetic else _raw_states
        self._prev: np.ndarray | None = None  # (2, 2): k, l at the last sample
        self._last: np.ndarray | None = None  # the last state kept before validate's insertions

    def push(self, k, l) -> np.ndarray:  # noqa: E741
        cur = np.stack([_positions("k", np.asarray(k, dtype=np.float64).reshape(1, 2))[0],
                        _positions("l", np.asarray(l, dtype=np.float64).reshape(1, 2))[0]])
        prev, self._prev = self._prev, cur
        if prev is None:
            return np.zeros((0, 4), dtype=np.int8)
        s = self._raw(np.stack([prev[0], cur[0]]), np.stack([prev[1], cur[1]]), self.q)[0]
        last, out = self._last, [s]
        if last is not None and self.collapse and (s == last).all():
            return np.zeros((0, 4), dtype=np.int8)
        if last is not None and self.validate:
            ins, needed = _intermediates(np.stack([last, s]), np.zeros(2, dtype=bool))
            if needed[0]:
                out = [ins[0], s]
        self._last = s
        return np.stack(out).astype(np.int8)
