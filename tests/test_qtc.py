"""QTC state chains (hriml.qsr.qtc): the STRANDS QSR library's expected outputs, closed-form cases, bad input."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from hriml.qsr.qtc import OnlineQTC, QTCChain, qtc_states, reference_trace
from hriml.qsr.states import all_states

DATA = Path(__file__).parent / "data" / "qtc_reference"
CSV = DATA / "data1.csv"

# file name suffix -> STRANDS dynamic_args of the test that wrote it (qsr_lib/tests/qtc*s_tester.py)
OPTIONS = {
    "defaults": {},
    "q_factor_2p0": {"quantisation_factor": 2.0},
    "validate_nocollapse": {"validate": True, "no_collapse": True},
    "validate_nonocollapse": {"validate": True, "no_collapse": False},
    "novalidate_nocollapse": {"validate": False, "no_collapse": True},
    "novalidate_nonocollapse": {"validate": False, "no_collapse": False},
    "qsrs_for_global_namespace": {"qsrs_for": [("o2", "o1")]},
    "qsrs_for_qsr_namespace": {"qsrs_for": [("o1", "o2")]},
}
REFERENCE_FILES = sorted(p.name for p in DATA.glob("data1_*.txt"))


def test_all_reference_files_present():
    assert len(REFERENCE_FILES) == 24
    assert {f.split("_", 2)[1] for f in REFERENCE_FILES} == {"qtcbs", "qtccs", "qtcbcs"}


@pytest.mark.parametrize("strands_arithmetic", [False, True])
@pytest.mark.parametrize("name", REFERENCE_FILES)
def test_matches_strands_reference(name, strands_arithmetic):
    qsr, option = Path(name).stem[len("data1_") :].split("_", 1)
    expected = json.loads((DATA / name).read_text())
    assert reference_trace(CSV, qsr, OPTIONS[option], strands_arithmetic=strands_arithmetic) == expected


def _walk(n=400, seed=1):
    rng = np.random.default_rng(seed)
    k = np.cumsum(rng.normal(0, 0.1, (n, 2)), axis=0)
    l = k + np.array([1.0, 0.5]) + np.cumsum(rng.normal(0, 0.1, (n, 2)), axis=0) * 0.5  # noqa: E741
    return k, l


def _states(k, l, variant="qtcc", **kw):  # noqa: E741
    kw.setdefault("validate", False)
    kw.setdefault("collapse", False)
    return qtc_states(np.asarray(k, float), np.asarray(l, float), variant, **kw)


def test_k_approaches_stationary_l():
    k = [[0, 0], [1, 0], [2, 0], [3, 0]]
    l = [[5, 0]] * 4  # noqa: E741
    assert _states(k, l).strings() == ["-,0,0,0"] * 3
    assert _states(k, l, "qtcb").strings() == ["-,0"] * 3
    assert _states(k, l, collapse=True).strings() == ["-,0,0,0"]


def test_both_move_apart():
    k = [[0, 0], [-1, 0], [-2, 0]]
    l = [[1, 0], [2, 0], [3, 0]]  # noqa: E741
    assert _states(k, l).strings() == ["+,+,0,0"] * 2


def test_side_convention_left_is_minus():
    # data1 row 1: o1 stays at (5, 5), o2 steps from (2, 2) to (2, 3): to the left of its line to o1.
    k = [[5, 5], [5, 5]]
    l = [[2, 2], [2, 3]]  # noqa: E741
    assert _states(k, l).strings() == ["0,-,0,-"]
    assert _states(l, k).strings() == ["-,0,-,0"]
    # k faces l along +x; a step to +y is to its left, to -y to its right
    assert _states([[0, 0], [0, 1]], [[3, 0], [3, 0]]).strings() == ["0,0,-,0"]
    assert _states([[0, 0], [0, -1]], [[3, 0], [3, 0]]).strings() == ["0,0,+,0"]
    # l faces k along -x; a step to -y is to its left
    assert _states([[0, 0], [0, 0]], [[3, 0], [3, -1]]).strings() == ["0,0,0,-"]


def test_diagonal_move_sets_both_symbols():
    assert _states([[0, 0], [1, 1]], [[1, 1], [1, 1]]).strings() == ["-,0,0,0"]
    assert _states([[0, 0], [1, 0]], [[1, 1], [1, 1]]).strings() == ["-,0,+,0"]


def test_quantisation_threshold_suppresses_small_moves():
    k = [[0, 0], [0.05, 0.02], [0.5, 0.3]]
    l = [[5, 0], [5, 0], [5, 0]]  # noqa: E741
    assert _states(k, l).strings() == ["-,0,-,0", "-,0,-,0"]
    assert _states(k, l, quantisation_threshold=0.1).strings() == ["0,0,0,0", "-,0,-,0"]
    # along-line 0.45 exceeds 0.3 but the sideways 0.28 does not
    assert _states(k, l, quantisation_threshold=0.3).strings() == ["0,0,0,0", "-,0,0,0"]
    assert _states(k, l, quantisation_threshold=10.0).strings() == ["0,0,0,0", "0,0,0,0"]


def test_identical_positions_give_zero_symbols():
    # k and l at one point at the earlier frame: the double cross is undefined -> every symbol 0
    k = [[1, 1], [2, 1], [3, 1]]
    l = [[1, 1], [1, 2], [1, 2]]  # noqa: E741
    with np.errstate(all="raise"):
        chain = _states(k, l)
    assert chain.strings()[0] == "0,0,0,0"
    assert chain.strings()[1] != "0,0,0,0"


def test_collapse_removes_consecutive_duplicates_only():
    k, l = _walk()  # noqa: E741
    raw = _states(k, l)
    col = _states(k, l, collapse=True)
    s = raw.states
    keep = np.r_[True, (s[1:] != s[:-1]).any(axis=1)]
    np.testing.assert_array_equal(col.states, s[keep])
    np.testing.assert_array_equal(col.timestamps, raw.timestamps[keep])
    assert (np.diff(col.indices()) != 0).all()
    assert len(raw) == len(k) - 1


def test_timestamps_are_later_frames():
    k = [[0, 0], [1, 0], [1, 0], [2, 0]]
    l = [[5, 0]] * 4  # noqa: E741
    chain = _states(k, l, timestamps=[0.5, 1.0, 2.0, 2.5])
    np.testing.assert_array_equal(chain.timestamps, [1.0, 2.0, 2.5])
    chain = _states(k, l, collapse=True, timestamps=[0.5, 1.0, 2.0, 2.5])
    assert chain.strings() == ["-,0,0,0", "0,0,0,0", "-,0,0,0"]
    np.testing.assert_array_equal(chain.timestamps, [1.0, 2.0, 2.5])


def _assert_legal(chain: QTCChain):
    s = chain.states.astype(int)
    both_c = ~(chain.is_b[1:] | chain.is_b[:-1])
    jump = np.abs(np.diff(s, axis=0)) > 1
    if s.shape[1] == 4:
        jump[:, 2:] &= both_c[:, None]
    assert not jump.any()


@pytest.mark.parametrize("variant", ["qtcb", "qtcc", "qtcbc"])
def test_validate_gives_legal_transitions(variant):
    k, l = _walk()  # noqa: E741
    raw = _states(k, l, variant, collapse=True)
    val = _states(k, l, variant, collapse=True, validate=True)
    assert np.abs(np.diff(raw.states.astype(int), axis=0)).max() == 2  # the walk does jump
    _assert_legal(val)
    # the original states are all there, in order, with intermediates only in between
    np.testing.assert_array_equal(val.states[~val.inserted], raw.states)
    assert not val.inserted[0]
    assert (np.diff(val.timestamps) >= 0).all()


def test_validate_inserts_intermediate_states():
    # k: towards, then away from l -> '-,0' -> '0,0' -> '+,0'
    k = [[0, 0], [1, 0], [0, 0]]
    l = [[5, 0]] * 3  # noqa: E741
    chain = _states(k, l, "qtcb", validate=True, timestamps=[0.0, 1.0, 2.0])
    assert chain.strings() == ["-,0", "0,0", "+,0"]
    np.testing.assert_array_equal(chain.inserted, [False, True, False])
    np.testing.assert_array_equal(chain.timestamps, [1.0, 2.0, 2.0])
    # k stops approaching while l starts approaching: '-,0' -> '0,-' goes through '0,0'
    k = [[0, 0], [1, 0], [1, 0]]
    l = [[5, 0], [5, 0], [4, 0]]  # noqa: E741
    assert _states(k, l, "qtcb", validate=True).strings() == ["-,0", "0,0", "0,-"]


def test_qtcbc_switches_on_distance():
    k = [[0, 0], [1, 0], [2, 0], [3, 0]]
    l = [[3.5, 0]] * 4  # noqa: E741 -- distances at the later frames: 2.5, 1.5, 0.5
    chain = _states(k, l, "qtcbc", distance_threshold=1.0)
    assert chain.strings() == ["-,0", "-,0", "-,0,0,0"]
    np.testing.assert_array_equal(chain.is_b, [True, True, False])
    np.testing.assert_array_equal(chain.indices(), [81 + 1, 81 + 1, 13])
    assert _states(k, l, "qtcbc", distance_threshold=1.0, collapse=True).strings() == ["-,0", "-,0,0,0"]
    assert _states(k, l, "qtcbc", distance_threshold=10.0).strings() == ["-,0,0,0"] * 3


def test_chain_types_and_indices():
    k, l = _walk(50)  # noqa: E741
    for variant, n in (("qtcb", 2), ("qtcc", 4), ("qtcbc", 4)):
        chain = qtc_states(k, l, variant)
        assert chain.states.dtype == np.int8 and chain.states.shape == (len(chain), n)
        assert chain.timestamps.dtype == np.float64 and chain.timestamps.shape == (len(chain),)
        assert chain.variant == variant and len(chain.strings()) == len(chain)
    chain = qtc_states(k, l, "qtcc")
    np.testing.assert_array_equal(all_states(4)[chain.indices()], chain.states)
    with pytest.raises(AttributeError):
        chain.variant = "qtcb"


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"k": np.zeros((5, 3))}, "k must have shape"),
        ({"l": np.zeros(5)}, "l must have shape"),
        ({"l": np.zeros((4, 2))}, "same length"),
        ({"k": np.zeros((1, 2)), "l": np.zeros((1, 2))}, "at least 2 timestamps"),
        ({"k": np.array([[0, 0], [np.nan, 0], [1, 1], [2, 2], [3, 3]])}, "k must be finite"),
        ({"l": np.array([[0, 0], [np.inf, 0], [1, 1], [2, 2], [3, 3]])}, "l must be finite"),
        ({"timestamps": np.array([0, 1, 1, 2, 3.0])}, "strictly increasing"),
        ({"timestamps": np.array([0, 2, 1, 3, 4.0])}, "strictly increasing"),
        ({"timestamps": np.arange(4.0)}, "timestamps must have shape"),
        ({"timestamps": np.array([0, 1, np.nan, 3, 4])}, "timestamps must be finite"),
        ({"quantisation_threshold": -0.1}, "quantisation_threshold"),
        ({"distance_threshold": -1.0}, "distance_threshold"),
        ({"variant": "qtcd"}, "variant must be one of"),
    ],
)
def test_bad_input(kwargs, match):
    args = {"k": np.arange(10.0).reshape(5, 2), "l": np.ones((5, 2)), "variant": "qtcc"} | kwargs
    k, l, variant = args.pop("k"), args.pop("l"), args.pop("variant")  # noqa: E741
    with pytest.raises(ValueError, match=match):
        qtc_states(k, l, variant, **args)


def test_reference_trace_bad_arguments():
    with pytest.raises(ValueError, match="qsr must be one of"):
        reference_trace(CSV, "qtcds", {})
    with pytest.raises(ValueError, match="unknown options"):
        reference_trace(CSV, "qtccs", {"quantisation": 1.0})


def test_online_qtc_gives_the_offline_chain_sample_by_sample():
    from hriml.qsr.qtc import OnlineQTC

    rng = np.random.default_rng(3)
    k = np.cumsum(rng.normal(0, 0.3, (200, 2)), axis=0)
    l = np.cumsum(rng.normal(0, 0.3, (200, 2)), axis=0)  # noqa: E741
    for validate in (True, False):
        for collapse in (True, False):
            ref = qtc_states(k, l, "qtcc", quantisation_threshold=0.1, validate=validate, collapse=collapse)
            online = OnlineQTC(0.1, validate=validate, collapse=collapse)
            got = np.concatenate([online.push(a, b) for a, b in zip(k, l)])
            np.testing.assert_array_equal(got, ref.states)


def _strands_step(k0, k1, l0, l1, q):
    """One QTC_C state the way the STRANDS library's ``_create_qtc_representation`` reaches it, one step in
    scalar floats: the double cross is four construction points, the ends of the line through k0 and l0
    extended by half their distance on both sides and of the perpendiculars through k0 and l0 (k0 + (l0 - k0)
    turned by +90 deg, both shifted back by half of that); each new position is tested against a directed line
    by ``(p - a) x (b - a)`` and by its distance ``|det| / |b - a|`` (``numpy.linalg.det``) > q."""

    def test(p, a, b, side=False):
        s = (p[0] - a[0]) * (b[1] - a[1]) - (b[0] - a[0]) * (p[1] - a[1])
        with np.errstate(divide="ignore", invalid="ignore"):
            dist = abs(np.linalg.det(np.array([[b[0] - a[0], b[1] - a[1]], [p[0] - a[0], p[1] - a[1]]])))
            dist = dist / math.sqrt((b[0] - a[0]) ** 2 + (b[1] - a[1]) ** 2)
        r = -1 if (s > 0 and dist > q) else 1 if (s < 0 and dist > q) else 0
        return -r if side else r

    d = (l0[0] - k0[0], l0[1] - k0[1])
    ext_k = (k0[0] + (k0[0] - l0[0]) / 2, k0[1] + (k0[1] - l0[1]) / 2)
    ext_l = (l0[0] + (l0[0] - k0[0]) / 2, l0[1] + (l0[1] - k0[1]) / 2)
    end = (k0[0] + -d[1], k0[1] + d[0])
    half = ((k0[0] - end[0]) / 2, (k0[1] - end[1]) / 2)
    pk = ((k0[0] + half[0], k0[1] + half[1]), (end[0] + half[0], end[1] + half[1]))
    pl = tuple((x + d[0], y + d[1]) for x, y in pk)
    return [test(k1, *pk), test(l1, pl[1], pl[0]), test(k1, ext_k, ext_l, True), test(l1, ext_l, ext_k, True)]


def test_still_agent_gets_zero_unless_strands_arithmetic():
    # k stays exactly at a point that is not a whole number while l walks at random: the calculus gives k's
    # symbols (a, c) 0; STRANDS' construction lines leave ~1e-16 of rounding that a threshold of 0 keeps
    rng = np.random.default_rng(4)
    n = 300
    l = np.cumsum(rng.normal(0, 0.3, (n, 2)), axis=0) + [2.3, -1.7]  # noqa: E741
    k = np.tile([0.37, 1.91], (n, 1))
    default = _states(k, l)
    strands = _states(k, l, strands_arithmetic=True)
    assert (default.states[:, [0, 2]] == 0).all()
    assert (strands.states[:, [0, 2]] != 0).mean() > 0.05  # the library's + and - from noise
    expected = [_strands_step(k[i], k[i + 1], l[i], l[i + 1], 0.0) for i in range(n - 1)]
    np.testing.assert_array_equal(strands.states, expected)
    # l moves: its symbols are the same either way; a threshold above the rounding removes k's noise too
    np.testing.assert_array_equal(strands.states[:, [1, 3]], default.states[:, [1, 3]])
    np.testing.assert_array_equal(_states(k, l, strands_arithmetic=True, quantisation_threshold=1e-9).states,
                                  _states(k, l, quantisation_threshold=1e-9).states)


def test_strands_arithmetic_with_a_threshold_and_online():
    rng = np.random.default_rng(5)
    k = np.cumsum(rng.normal(0, 0.1, (200, 2)), axis=0)
    l = np.cumsum(rng.normal(0, 0.1, (200, 2)), axis=0) + 1.0  # noqa: E741
    k[50:80] = k[50]  # a still spell
    got = _states(k, l, strands_arithmetic=True, quantisation_threshold=0.05).states
    expected = [_strands_step(k[i], k[i + 1], l[i], l[i + 1], 0.05) for i in range(len(k) - 1)]
    np.testing.assert_array_equal(got, expected)
    ref = qtc_states(k, l, "qtcc", strands_arithmetic=True)
    online = OnlineQTC(strands_arithmetic=True)
    np.testing.assert_array_equal(np.concatenate([online.push(a, b) for a, b in zip(k, l)]), ref.states)
