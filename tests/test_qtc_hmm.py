"""QTC HMMs (hriml.qsr.hmm, hmm_draw, hmm_onnx): checked against properties and references, seed 003 §II-C.

References: the STRANDS QSR library's CND rule and matrices (qsr_hmm_rep/src/hmmrep_hmms/
qtc_hmm_abstractclass.py), transcribed loop by loop below; hmmlearn's forward score; a hand-written
log-space forward-backward with one Baum-Welch step.
"""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from hmmlearn.hmm import CategoricalHMM
from scipy.special import logsumexp

from hriml.qsr.hmm import PRESETS, QTCHMM, QTCClassifier, QTCHMMParams, chain_to_indices, legal_transitions
from hriml.qsr.states import parse_state, state_index


def idx(text: str) -> int:
    return int(state_index(parse_state(text)))


def strands_cnd(n_symbols: int) -> np.ndarray:
    """STRANDS' pairwise loop (qtc_hmm_abstractclass._create_transition_matrix), written as literally as it reads."""
    qtc = np.array(list(itertools.product((-1, 0, 1), repeat=n_symbols)))
    n = len(qtc)
    legal = np.zeros((n, n), dtype=bool)
    for i1 in range(n):
        for i2 in range(i1 + 1, n):
            ok = np.max(np.abs(qtc[i1] - qtc[i2])) != 2
            if ok:
                for j1, j2 in itertools.combinations(range(n_symbols), 2):
                    p1, p2 = qtc[i1, [j1, j2]], qtc[i2, [j1, j2]]
                    if np.abs(p1).sum() == 1 and np.abs(p2).sum() == 1:
                        if np.max(np.abs(p1 - p2)) > 0 and (p1 - p2).sum() != 1:
                            ok = False
                            break
            legal[i1, i2] = legal[i2, i1] = ok
    return legal


def passing_chain(side: int, rng: np.random.Generator) -> np.ndarray:
    """A collapsed QTC_C pass-by chain: the human passes on the left (side -1) or the right (+1)."""
    s = side
    chain = [(-1, -1, 0, 0), (-1, -1, s, 0), (-1, -1, s, s)]
    if rng.random() < 0.5:
        chain.append((-1, 0, s, s))
    chain += [(0, 0, s, s), (1, 1, s, s)]
    if rng.random() < 0.5:
        chain.append((1, 1, 0, s))
    chain.append((1, 1, 0, 0))
    return np.array(chain, dtype=np.int8)


@pytest.fixture(scope="module")
def data():
    rng = np.random.default_rng(3)
    train = {"left": [passing_chain(-1, rng) for _ in range(8)], "right": [passing_chain(1, rng) for _ in range(8)]}
    test = [(lab, passing_chain(side, rng)) for _ in range(6) for lab, side in (("left", -1), ("right", 1))]
    return train, test


@pytest.fixture(scope="module")
def classifier(data):
    return QTCClassifier("seed").fit(data[0])


# -- CND --------------------------------------------------------------------------------------------------
def test_cnd_matches_strands_loop_and_hand_counts():
    legal = legal_transitions(4)
    assert legal.shape == (81, 81) and legal.dtype == bool
    np.testing.assert_array_equal(legal, strands_cnd(4))
    np.testing.assert_array_equal(legal_transitions(2), strands_cnd(2))
    assert (legal == legal.T).all() and not legal.diagonal().any()
    # by hand: (0,0,0,0) reaches all 80 others; (-,-,-,-) only states in {-,0}^4 (15);
    # (+,0,0,0): a stays + (26 states) or a -> 0 with b,c,d staying 0 (1 state): 27
    assert legal[idx("0000")].sum() == 80
    assert legal[idx("----")].sum() == 15
    assert legal[idx("+000")].sum() == 27
    assert not legal[idx("--00"), idx("++00")]  # - -> + jump (continuity)
    assert not legal[idx("+000"), idx("0+00")]  # a leaves 0... b enters: dominance
    assert legal[idx("--00"), idx("---0")] and legal[idx("--++"), idx("00++")]


# -- initial matrices -------------------------------------------------------------------------------------
def test_initial_matrices_seed_preset():
    h = QTCHMM("seed")
    a, e = h.transmat, h.emissionprob
    assert a.shape == (83, 83) and e.shape == (83, 83)
    np.testing.assert_allclose(a.sum(1), 1.0)
    np.testing.assert_allclose(e.sum(1), 1.0)
    np.testing.assert_allclose(a[0, 1:82], 1 / 81)
    assert a[0, 0] == 0 and a[0, 82] == 0 and (a[:, 0] == 0).all() and a[82, 82] == 1.0
    legal = legal_transitions()
    for s in (idx("--00"), idx("0000"), idx("+-0+")):
        row = a[1 + s, 1:82]
        allowed = legal[s] | (np.arange(81) == s)
        assert np.allclose(row[allowed], row[allowed][0]) and np.isclose(a[1 + s, 82], row[allowed][0])
        assert np.allclose(row[~allowed], 1e-10 / (1 + 1e-10 * 81), rtol=1e-6)
    assert np.isclose(e[5, 5], 0.95) and np.allclose(np.delete(e[5], 5), 0.05 / 82)


def test_initial_matrices_strands_preset_reproduce_strands_construction():
    size = 83
    trans = np.zeros((size, size))
    trans[1:82, 1:82] = strands_cnd(4)
    trans[trans == 0] = 0.00001
    trans[0] = 1
    trans[:, 0] = 0
    trans[:, -1] = 1
    trans[0, -1] = 0
    trans[-1] = 0
    trans += np.eye(size) * 0.00001
    trans[0, 0] = 0
    trans /= trans.sum(1, keepdims=True)
    emi = np.eye(size)
    emi[emi == 0] = 0.0001
    emi /= emi.sum(1, keepdims=True)
    h = QTCHMM("strands")
    np.testing.assert_allclose(h.transmat, trans, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(h.emissionprob, emi, rtol=1e-12)
    assert PRESETS["seed"].emission_correct == 0.95 and PRESETS["seed"].pseudo_transition == 1e-10


# -- forward / Baum-Welch against references --------------------------------------------------------------
def hmmlearn_model(h: QTCHMM) -> CategoricalHMM:
    m = CategoricalHMM(n_components=83, n_features=83, init_params="", params="")
    m.startprob_, m.transmat_, m.emissionprob_ = h.startprob, h.transmat, h.emissionprob
    return m


def test_log_likelihood_matches_hmmlearn_score(classifier, data):
    chains = [data[0]["left"][0], data[0]["right"][1], np.array([idx("--00"), idx("++00"), idx("0+0-")])]
    for h in (QTCHMM(), QTCHMM("strands"), classifier.models["left"]):
        m = hmmlearn_model(h)
        for c in chains:
            assert np.isclose(h.log_likelihood(c), m.score(h.pad(c)[:, None]), rtol=1e-10, atol=1e-8)


def forward_backward(pi, a, b, obs):
    with np.errstate(divide="ignore"):
        lp, la, lb = np.log(pi), np.log(a), np.log(b)
    t_len, k = len(obs), len(pi)
    fa, bb = np.zeros((t_len, k)), np.zeros((t_len, k))
    fa[0] = lp + lb[:, obs[0]]
    for t in range(1, t_len):
        fa[t] = logsumexp(fa[t - 1][:, None] + la, axis=0) + lb[:, obs[t]]
    for t in range(t_len - 2, -1, -1):
        bb[t] = logsumexp(la + lb[:, obs[t + 1]] + bb[t + 1], axis=1)
    ll = logsumexp(fa[-1])
    gamma = np.exp(fa + bb - ll)
    xi = np.zeros((k, k))
    for t in range(t_len - 1):
        xi += np.exp(fa[t][:, None] + la + lb[:, obs[t + 1]] + bb[t + 1] - ll)
    return ll, gamma, xi


def test_hmmlearn_baum_welch_step_matches_hand_written_forward_backward():
    rng = np.random.default_rng(0)
    pi = np.array([0.6, 0.3, 0.1])
    a = rng.dirichlet(np.ones(3), size=3)
    a[0, 2] = 0.0  # a forbidden transition stays forbidden
    a /= a.sum(1, keepdims=True)
    b = rng.dirichlet(np.ones(4), size=3)
    seqs = [rng.integers(0, 4, size=n) for n in (9, 14, 5)]
    xi_sum, obs_sum, ll_sum = np.zeros((3, 3)), np.zeros((3, 4)), 0.0
    for s in seqs:
        ll, gamma, xi = forward_backward(pi, a, b, s)
        ll_sum += ll
        xi_sum += xi
        for t, o in enumerate(s):
            obs_sum[:, o] += gamma[t]
    m = CategoricalHMM(n_components=3, n_features=4, init_params="", params="te", n_iter=1, tol=0.0)
    m.startprob_, m.transmat_, m.emissionprob_ = pi.copy(), a.copy(), b.copy()
    m.fit(np.concatenate(seqs)[:, None], [len(s) for s in seqs])
    assert np.isclose(m.monitor_.history[-1], ll_sum)
    np.testing.assert_allclose(m.transmat_, xi_sum / xi_sum.sum(1, keepdims=True), rtol=1e-8)
    np.testing.assert_allclose(m.emissionprob_, obs_sum / obs_sum.sum(1, keepdims=True), rtol=1e-8)
    assert m.transmat_[0, 2] == 0.0


def test_fit_properties(classifier, data):
    left = classifier.models["left"]
    h = np.array(left.history_)
    assert len(h) >= 2 and (np.diff(h) >= -1e-8 * np.abs(h[1:])).all()  # EM never decreases
    for m in classifier.models.values():
        np.testing.assert_allclose(m.transmat.sum(1), 1.0)
        np.testing.assert_allclose(m.emissionprob.sum(1), 1.0)
        assert (m.transmat[1:82, 1:82] > 0).all()  # pseudo-transitions re-applied
    # an illegal, never seen transition stays at pseudo level
    assert 0 < left.transmat[1 + idx("--00"), 1 + idx("++00")] < 1e-8
    trained = QTCHMM().score_many(data[0]["left"]).sum()
    assert left.score_many(data[0]["left"]).sum() > trained


def test_classifies_left_versus_right_passing(classifier, data):
    labels = [lab for lab, _ in data[1]]
    assert classifier.predict_many([c for _, c in data[1]]) == labels
    assert [classifier.predict(c) for _, c in data[1]] == labels
    assert set(classifier.log_likelihoods(data[1][0][1])) == {"left", "right"}


# -- unseen and bad input ---------------------------------------------------------------------------------
def test_unseen_transition_and_state_give_finite_low_log_likelihood(classifier):
    illegal = np.array([(-1, -1, 0, 0), (1, 1, 0, 0)])
    legal = np.array([(-1, -1, 0, 0), (-1, -1, -1, 0), (-1, -1, -1, -1), (0, 0, -1, -1), (1, 1, -1, -1), (1, 1, 0, 0)])
    jumped = legal.copy()
    jumped[3] = (1, 1, 1, 1)  # (-,-,-,-) -> (+,+,+,+) -> (+,+,-,-): illegal jumps or an emission error
    unseen_state = np.array([(-1, -1, 0, 0), (0, 1, 0, -1)])
    for m in classifier.models.values():
        ll = m.log_likelihood(illegal)
        assert np.isfinite(ll) and ll < -15
        assert np.isfinite(m.log_likelihood(unseen_state))
    left = classifier.models["left"]
    assert np.isfinite(left.log_likelihood(jumped))
    assert left.log_likelihood(jumped) < left.log_likelihood(legal) - 15  # >= one pseudo event (1e-10)


def test_without_pseudo_transitions_an_illegal_jump_is_minus_inf():
    h = QTCHMM(QTCHMMParams(pseudo_transition=0.0, emission_correct=1.0, pseudo_emission=0.0))
    assert h.log_likelihood(np.array([(-1, -1, 0, 0), (1, 1, 0, 0)])) == -np.inf
    assert np.isfinite(h.log_likelihood(np.array([(-1, -1, 0, 0), (-1, -1, -1, 0)])))


@pytest.mark.parametrize("chain, match", [
    (np.zeros((0,), dtype=int), "empty"),
    (np.zeros((0, 4), dtype=int), "empty"),
    (np.array([3, 81]), "out of range"),
    (np.array([-1, 3]), "out of range"),
    (np.array([[0, 1, 2, 0]]), "-1, 0 or"),
    (np.zeros((3, 3), dtype=int), "shape"),
    (np.array([0.5, 1.0]), "integer"),
])
def test_bad_chains_raise_clear_errors(chain, match):
    with pytest.raises(ValueError, match=match):
        QTCHMM().log_likelihood(chain)


def test_chain_forms_agree_and_fit_needs_chains():
    forms = [np.array([0, 40, 80]), np.array([(-1, -1, -1, -1), (0, 0, 0, 0), (1, 1, 1, 1)]),
             ["-,-,-,-", "0000", "++++"]]
    for f in forms:
        np.testing.assert_array_equal(chain_to_indices(f), [0, 40, 80])
    with pytest.raises(ValueError, match="no chains"):
        QTCHMM().fit([])
    with pytest.raises(ValueError, match="unknown preset"):
        QTCHMM("ghmm")
    with pytest.raises(ValueError, match="emission_correct"):
        QTCHMMParams(emission_correct=0.0)


# -- persistence ------------------------------------------------------------------------------------------
def test_save_load_roundtrip_and_bad_files(classifier, data, tmp_path):
    chains = [c for _, c in data[1]]
    m = classifier.models["right"]
    loaded = QTCHMM.load(m.save(tmp_path / "right.npz"))
    np.testing.assert_array_equal(loaded.transmat, m.transmat)
    assert loaded.params == m.params and loaded.history_ == m.history_
    np.testing.assert_array_equal(loaded.score_many(chains), m.score_many(chains))
    clf = QTCClassifier.load(classifier.save(tmp_path / "clf.npz"))
    assert clf.labels == classifier.labels
    np.testing.assert_array_equal(clf.log_likelihood_matrix(chains), classifier.log_likelihood_matrix(chains))
    (tmp_path / "bad.npz").write_bytes(b"not a zip file")
    with pytest.raises(ValueError, match="not a readable"):
        QTCHMM.load(tmp_path / "bad.npz")
    with pytest.raises(ValueError, match="format"):
        QTCClassifier.load(tmp_path / "right.npz")
    with pytest.raises(FileNotFoundError):
        QTCHMM.load(tmp_path / "missing.npz")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bad.npz", "clf.npz", "right.npz"]  # no temp files


# -- ONNX -------------------------------------------------------------------------------------------------
def test_onnx_export_parity_and_metadata(classifier, data, tmp_path):
    from hriml.qsr.hmm_onnx import OnnxQTCClassifier, export_classifier

    path = export_classifier(classifier, tmp_path / "qtc.onnx")
    onnx_clf = OnnxQTCClassifier(path)
    assert onnx_clf.labels == ["left", "right"] and onnx_clf.metadata["hriml.kind"] == "qtc_hmm"
    assert float(onnx_clf.metadata["hriml.parity_max_abs_error"]) <= 1e-6
    rng = np.random.default_rng(1)
    chains = [c for _, c in data[1]] + [rng.integers(0, 81, size=n) for n in (1, 30, 100)]
    for batch in (chains[:1], chains[:5], chains):
        np.testing.assert_allclose(onnx_clf.log_likelihoods(batch), classifier.log_likelihood_matrix(batch),
                                   rtol=1e-9, atol=1e-6)
    assert onnx_clf.predict(chains) == classifier.predict_many(chains)
    with pytest.raises(ValueError, match="empty"):
        onnx_clf.log_likelihoods([np.array([], dtype=int)])


def test_onnx_parity_error_is_raised_and_nothing_written(classifier, tmp_path, monkeypatch):
    from hriml.qsr import hmm_onnx

    monkeypatch.setitem(hmm_onnx.TOLERANCES, "float32", (0.0, 0.0))
    with pytest.raises(hmm_onnx.OnnxParityError, match="differs from NumPy"):
        hmm_onnx.export_classifier(classifier, tmp_path / "f32.onnx", dtype="float32")
    assert list(tmp_path.iterdir()) == []
    (tmp_path / "junk.onnx").write_bytes(b"junk")
    with pytest.raises(ValueError, match="not a loadable"):
        hmm_onnx.OnnxQTCClassifier(tmp_path / "junk.onnx")


# -- drawing ----------------------------------------------------------------------------------------------
def test_draw_writes_png(classifier, tmp_path):
    from hriml.qsr.hmm_draw import draw_hmm, expected_occupancy, pruned_graph

    m = classifier.models["left"]
    depth, edges = pruned_graph(m, 0.15)
    assert edges and all(p > 0.15 for _, _, p in edges)
    assert 1 + idx("--00") in depth  # every training chain starts there
    occ = expected_occupancy(m)
    assert occ.shape == (81,) and np.isclose(occ.sum(), 1.0) and occ.argmax() in [s - 1 for s in depth if s]
    path = draw_hmm(m, tmp_path / "fig8.png")
    head = path.read_bytes()[:8]
    assert head == b"\x89PNG\r\n\x1a\n" and path.stat().st_size > 1000
    assert draw_hmm(QTCHMM(), tmp_path / "untrained.png", show_start_end=True).stat().st_size > 1000


def test_online_forward_matches_the_batch_log_likelihoods():
    from hriml.qsr.hmm import OnlineForward, QTCClassifier

    rng = np.random.default_rng(5)
    chains = {lab: [rng.integers(0, 81, int(rng.integers(2, 9))) for _ in range(6)] for lab in ("a", "b")}
    clf = QTCClassifier("seed").fit(chains)
    online = OnlineForward(clf)
    chain = rng.integers(0, 81, 12)
    for i, s in enumerate(chain):
        online.push([s])
        ref = clf.log_likelihoods(chain[: i + 1])
        np.testing.assert_allclose(online.log_likelihoods(), [ref["a"], ref["b"]], rtol=1e-10)
        assert (online.prefix_log_likelihoods() >= online.log_likelihoods()).all()
    online.reset()
    online.push(np.zeros((0, 4)))
    assert online.n == 0
