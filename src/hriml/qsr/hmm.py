"""Hidden Markov models over QTC_C state chains, one per behaviour, and a classifier (seed 003 §II-C, §III).

The HMM *structure* is the seed's contribution and is hand-written here: the legal transitions of QTC's
conceptual neighbourhood diagram (CND), the start and end states, the "correct emission" matrix and the
pseudo-transitions. It follows the STRANDS QSR library (``strands-project/strands_qsr_lib``, MIT,
``qsr_hmm_rep/src/hmmrep_hmms/qtc_hmm_abstractclass.py`` and ``hmm_abstractclass.py``), which trained the
same models with ghmm; our code is written anew. Baum-Welch (EM) is hmmlearn's ``CategoricalHMM`` (one EM
step per call so that ghmm's relative stopping rule can be used); the log-likelihood is a hand-written
log-space forward recursion, cross-checked against hmmlearn in the tests.

Layout of the 83 hidden states and the 83 observation symbols (QTC_C; STRANDS uses the same numbering)::

    0            start  (every padded chain begins with the start symbol)
    1 .. 81      QTC_C state ``i - 1`` in the ``hriml.qsr.states`` convention ((-,-,-,-) = 1, (+,+,+,+) = 81)
    82           end    (every padded chain ends with the end symbol; the end state is absorbing)

Initial transitions: start -> every QTC state uniformly (start -> end impossible), QTC -> CND-legal QTC
states and QTC -> end with equal weight, nothing -> start, end -> end = 1. Pseudo-transitions are then
added to every QTC -> QTC entry (legal or not), so illegal or unseen transitions keep a small probability.
Emissions: each state emits its own symbol with ``emission_correct``, the rest spread uniformly over the
other 82 symbols (this is exactly STRANDS' ``eye + 1e-4`` matrix for its value of ``emission_correct``).

Presets (``PRESETS``)::

    knob               "seed" (seed 003 §II-C)              "strands" (STRANDS qtc_hmm_abstractclass.py)
    emission_correct   0.95 (seed: 95 % correct)             1/(1 + 82e-4) = 0.99187 (eye, 1e-4 elsewhere)
    pseudo_transition  1e-10 (seed: P_pt = 1e-10)            1e-5
    pseudo_scale       "probability": added to every QTC ->  "weight": replaces the zero weights (illegal
                       QTC entry of the row-stochastic       and self) before normalising: legal weight 1,
                       matrix, rows renormalised             illegal 1e-5, QTC -> end 1
    self_transition    1.0: a self-transition is as likely   1e-5 on top of the pseudo weight (2e-5 in all):
                       as a CND neighbour (the seed is       STRANDS' chains are collapsed (no repeats)
                       silent; chains may hold repeats)
    pseudo_emission    1e-10 added to every emission after   0: ghmm keeps the trained emissions, so a
                       fitting (choice: see "Unseen" below)  symbol never seen in training scores -inf
    reapply_pseudo     True: pseudo-transitions added        False: ghmm leaves unused transitions to decay
                       again after fitting
    train              "te" (transitions and emissions)      "te" (ghmm ``baumWelch`` re-estimates both)
    n_iter, tol        500, 1e-4 relative                    500, 1e-4 relative (ghmm MAX_ITER_BW,
                                                             EPS_ITER_BW: stop if gain < 1e-4 * |log P|)

Unseen input: with the "seed" preset a chain with an unseen state or an illegal jump (e.g. (-,-,0,0) ->
(+,+,0,0)) gets a finite, very low log-likelihood: Baum-Welch sets the emission of a symbol absent from the
training chains to exactly 0, which ``pseudo_emission`` undoes, and ``reapply_pseudo`` keeps every
QTC -> QTC transition above zero. With ``pseudo_transition=0`` (and ``pseudo_emission=0``) an impossible
chain has log-likelihood ``-inf``: it is returned, not raised, so a classifier can still compare models.
Malformed input (empty chain, index outside 0..80, symbol outside {-1, 0, 1}) raises ``ValueError``.

CND legality (:func:`legal_transitions`), as STRANDS computes it from the QTC literature (Van de Weghe 2004;
continuity plus Galton's theory of dominance): a transition between two different states is legal iff
  (1) no symbol jumps directly between - and + (continuity), and
  (2) no symbol leaves 0 while another symbol enters 0 at the same instant (a symbol ``j`` going non-zero
      -> 0 together with a symbol ``k`` going 0 -> non-zero is illegal: 0 is dominant, the two changes
      cannot coincide). STRANDS tests this pairwise: for symbol pairs holding exactly one 0 in both states,
      a change of the pair is illegal.
The relation is symmetric; self-transitions are not part of the CND (STRANDS gives them pseudo weight).
"""

from __future__ import annotations

import io
import json
import logging
import warnings
from collections.abc import Hashable, Iterable, Mapping
from dataclasses import asdict, dataclass, fields
from pathlib import Path

import numpy as np
from scipy.special import logsumexp

from hriml.files import atomic_write
from hriml.qsr.states import all_states, n_states, parse_state, state_index

__all__ = [
    "PRESETS",
    "QTCClassifier",
    "QTCHMM",
    "QTCHMMParams",
    "chain_to_indices",
    "legal_transitions",
]

_FORMAT_HMM = "hriml.qtc_hmm/1"
_FORMAT_CLASSIFIER = "hriml.qtc_classifier/1"


def legal_transitions(n_symbols: int = 4) -> np.ndarray:
    """``(3**n, 3**n)`` bool: CND-legal transitions between *different* QTC states (diagonal False).

    Rule (see the module docstring; STRANDS ``qtc_hmm_abstractclass._create_transition_matrix``): no symbol
    jumps between - and +, and no symbol goes non-zero -> 0 while another goes 0 -> non-zero.
    """
    s = all_states(n_symbols).astype(np.int64)
    a, b = s[:, None, :], s[None, :, :]
    jump = (np.abs(a - b) == 2).any(axis=-1)
    leaves_zero = (a != 0) & (b == 0)  # symbol j: non-zero -> 0
    enters_zero = (a == 0) & (b != 0)  # symbol k: 0 -> non-zero
    dominance = leaves_zero.any(axis=-1) & enters_zero.any(axis=-1)  # j != k automatically
    legal = ~jump & ~dominance
    np.fill_diagonal(legal, False)
    return legal


@dataclass(frozen=True)
class QTCHMMParams:
    """Knobs of the QTC HMM (see the preset table in the module docstring)."""

    emission_correct: float = 0.95
    pseudo_transition: float = 1e-10
    pseudo_scale: str = "probability"
    self_transition: float = 1.0
    pseudo_emission: float = 1e-10
    reapply_pseudo: bool = True
    train: str = "te"
    n_iter: int = 500
    tol: float = 1e-4
    n_symbols: int = 4

    def __post_init__(self):
        if not 0.0 < self.emission_correct <= 1.0:
            raise ValueError(f"QTCHMMParams: emission_correct must be in (0, 1], got {self.emission_correct}")
        for name in ("pseudo_transition", "self_transition", "pseudo_emission", "tol"):
            v = getattr(self, name)
            if not (np.isfinite(v) and v >= 0):
                raise ValueError(f"QTCHMMParams: {name} must be finite and >= 0, got {v}")
        if self.pseudo_scale not in ("probability", "weight"):
            raise ValueError(f"QTCHMMParams: pseudo_scale must be 'probability' or 'weight', got {self.pseudo_scale!r}")
        if not self.train or set(self.train) - set("te"):
            raise ValueError(f"QTCHMMParams: train must be 't', 'e' or 'te', got {self.train!r}")
        if int(self.n_iter) < 0:
            raise ValueError(f"QTCHMMParams: n_iter must be >= 0, got {self.n_iter}")
        if self.n_symbols not in (2, 4):
            raise ValueError(f"QTCHMMParams: n_symbols must be 2 (QTC_B) or 4 (QTC_C), got {self.n_symbols}")

    @classmethod
    def from_dict(cls, d: Mapping) -> QTCHMMParams:
        known = {f.name for f in fields(cls)}
        unknown = set(d) - known
        if unknown:
            raise ValueError(f"QTCHMMParams: unknown keys {sorted(unknown)}")
        return cls(**dict(d))


PRESETS: dict[str, QTCHMMParams] = {
    "seed": QTCHMMParams(),
    "strands": QTCHMMParams(
        emission_correct=1.0 / (1.0 + 82e-4),
        pseudo_transition=1e-5,
        pseudo_scale="weight",
        self_transition=1e-5,
        pseudo_emission=0.0,
        reapply_pseudo=False,
    ),
}


def _params(params: QTCHMMParams | str | None) -> QTCHMMParams:
    if params is None:
        return PRESETS["seed"]
    if isinstance(params, str):
        if params not in PRESETS:
            raise ValueError(f"QTC HMM: unknown preset {params!r}; expected one of {sorted(PRESETS)}")
        return PRESETS[params]
    if not isinstance(params, QTCHMMParams):
        raise TypeError(f"QTC HMM: params must be a QTCHMMParams or a preset name, got {type(params).__name__}")
    return params


def chain_to_indices(chain, n_symbols: int = 4) -> np.ndarray:
    """A chain as QTC state indices (``int64 (T,)``, 0 .. 3**n - 1).

    Accepts indices ``(T,)``, symbols ``(T, n_symbols)`` in {-1, 0, 1}, or strings like ``'-,0,+,0'``.
    """
    n = n_states(n_symbols)
    if isinstance(chain, (list, tuple)) and chain and all(isinstance(c, str) for c in chain):
        arr = np.stack([parse_state(c) for c in chain])
    else:
        arr = np.asarray(chain)
    if arr.size == 0:
        raise ValueError("QTC chain: empty chain (expected at least one state)")
    if arr.dtype.kind not in "iuf" or (arr.dtype.kind == "f" and not np.all(arr == np.round(arr))):
        raise ValueError(f"QTC chain: expected integer state indices or symbols, got dtype {arr.dtype}")
    if arr.ndim == 1:
        if ((arr < 0) | (arr >= n)).any():
            raise ValueError(f"QTC chain: state index out of range 0 .. {n - 1} (got {arr.min()} .. {arr.max()})")
        return arr.astype(np.int64)
    if arr.ndim == 2 and arr.shape[1] == n_symbols:
        if not np.isin(arr, (-1, 0, 1)).all():
            raise ValueError("QTC chain: every symbol must be -1, 0 or +1")
        return state_index(arr.astype(np.int64))
    raise ValueError(f"QTC chain: expected shape (T,) of indices or (T, {n_symbols}) of symbols, got {arr.shape}")


class QTCHMM:
    """HMM over one behaviour's QTC chains: 81 QTC_C states + start + end (layout in the module docstring)."""

    def __init__(self, params: QTCHMMParams | str | None = None):
        self.params = _params(params)
        self.n_qtc = n_states(self.params.n_symbols)
        self.n_states = self.n_qtc + 2
        self.start, self.end = 0, self.n_qtc + 1
        self.startprob = np.zeros(self.n_states)
        self.startprob[self.start] = 1.0
        self.transmat = self._initial_transitions()
        self.emissionprob = self._initial_emissions()
        self.history_: list[float] = []
        self.fitted = False

    # -- structure --------------------------------------------------------------------------------------
    def structure_mask(self) -> np.ndarray:
        """Transitions that can exist at all: start -> QTC, QTC -> QTC, QTC -> end, end -> end."""
        k, q = self.n_states, slice(1, self.n_qtc + 1)
        mask = np.zeros((k, k), dtype=bool)
        mask[self.start, q] = True
        mask[q, q] = True
        mask[q, self.end] = True
        mask[self.end, self.end] = True
        return mask

    def _initial_transitions(self) -> np.ndarray:
        p, k, q = self.params, self.n_states, slice(1, self.n_qtc + 1)
        block = legal_transitions(p.n_symbols).astype(np.float64)
        if p.pseudo_scale == "weight":  # STRANDS: zero weights (illegal, self) become the pseudo weight
            block[block == 0] = p.pseudo_transition
        block += np.eye(self.n_qtc) * p.self_transition
        w = np.zeros((k, k))
        w[self.start, q] = 1.0
        w[q, q] = block
        w[q, self.end] = 1.0
        w[self.end, self.end] = 1.0
        if p.pseudo_scale == "weight":
            return _normalise_rows(w)
        w = _normalise_rows(w)
        w[q, q] += p.pseudo_transition
        return _normalise_rows(w)

    def _initial_emissions(self) -> np.ndarray:
        k, c = self.n_states, self.params.emission_correct
        e = np.full((k, k), (1.0 - c) / (k - 1))
        np.fill_diagonal(e, c)
        return e

    # -- data -------------------------------------------------------------------------------------------
    def pad(self, chain) -> np.ndarray:
        """Observation symbols of a chain: ``[start, idx + 1 ..., end]``."""
        idx = chain_to_indices(chain, self.params.n_symbols)
        return np.concatenate([[self.start], idx + 1, [self.end]]).astype(np.int64)

    # -- training ---------------------------------------------------------------------------------------
    def fit(self, chains: Iterable) -> QTCHMM:
        """Baum-Welch (hmmlearn ``CategoricalHMM``) from the current matrices on the padded chains.

        Stops after ``n_iter`` EM steps or when the gain is below ``tol * |log P|`` (ghmm's rule);
        ``history_`` holds the training log-likelihood before each step (non-decreasing for EM).

        Train on collapsed chains (no state repeated back to back: ``hriml.qsr.qtc`` default, as STRANDS):
        with repeats and trained emissions, EM tends to spend neighbouring hidden states on one symbol to
        model how long it lasts, and hidden state ``i`` then no longer stands for QTC state ``i - 1``.
        """
        from hmmlearn.hmm import CategoricalHMM  # training only: classifying needs no hmmlearn

        obs = [self.pad(c) for c in chains]
        if not obs:
            raise ValueError("QTCHMM.fit: no chains given")
        x = np.concatenate(obs)[:, None]
        lengths = [len(o) for o in obs]
        p = self.params
        model = CategoricalHMM(
            n_components=self.n_states, n_features=self.n_states, init_params="", params=p.train,
            n_iter=1, tol=0.0, implementation="scaling",
        )
        model.startprob_ = self.startprob.copy()
        model.transmat_ = self.transmat.copy()
        model.emissionprob_ = self.emissionprob.copy()
        self.history_ = []
        # hmmlearn logs "degenerate solution" (83 x 83 free parameters, short chains) on every call: the
        # structure and the pseudo-transitions are what keep it in check here
        hmm_log = logging.getLogger("hmmlearn.base")
        level = hmm_log.level
        hmm_log.setLevel(logging.ERROR)
        try:
            for _ in range(int(p.n_iter)):
                before_t, before_e = model.transmat_.copy(), model.emissionprob_.copy()
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore")
                    model.fit(x, lengths)
                self.history_.append(float(model.monitor_.history[-1]))
                # states no chain visits get all-zero rows from the M-step: keep their previous rows
                _restore_zero_rows(model.transmat_, before_t)
                _restore_zero_rows(model.emissionprob_, before_e)
                h = self.history_
                if len(h) >= 2 and h[-1] - h[-2] < p.tol * abs(h[-1]):
                    break
        finally:
            hmm_log.setLevel(level)
        trans, emis = model.transmat_.copy(), model.emissionprob_.copy()
        if p.reapply_pseudo and p.pseudo_transition > 0:
            q = slice(1, self.n_qtc + 1)
            trans[q, q] += p.pseudo_transition
            trans = _normalise_rows(trans)
        if p.pseudo_emission > 0:
            emis = _normalise_rows(emis + p.pseudo_emission)
        self.transmat, self.emissionprob = trans, emis
        self.fitted = True
        return self

    # -- scoring ----------------------------------------------------------------------------------------
    def log_likelihood(self, chain) -> float:
        """log P(start, chain, end) by the forward recursion in log space (``-inf`` if impossible)."""
        obs = self.pad(chain)
        with np.errstate(divide="ignore"):
            lt, le, ls = np.log(self.transmat), np.log(self.emissionprob), np.log(self.startprob)
        alpha = ls + le[:, obs[0]]
        for o in obs[1:]:
            alpha = logsumexp(alpha[:, None] + lt, axis=0) + le[:, o]
        return float(logsumexp(alpha))

    def score_many(self, chains: Iterable) -> np.ndarray:
        """Log-likelihood of every chain, ``float64 (N,)``."""
        return np.array([self.log_likelihood(c) for c in chains], dtype=np.float64)

    # -- persistence ------------------------------------------------------------------------------------
    def to_arrays(self, prefix: str = "") -> dict[str, np.ndarray]:
        return {
            f"{prefix}transmat": self.transmat,
            f"{prefix}emissionprob": self.emissionprob,
            f"{prefix}startprob": self.startprob,
            f"{prefix}params": np.array(json.dumps(asdict(self.params))),
            f"{prefix}history": np.array(self.history_, dtype=np.float64),
            f"{prefix}fitted": np.array(self.fitted),
        }

    @classmethod
    def from_arrays(cls, arrays: Mapping[str, np.ndarray], prefix: str = "", source: str = "") -> QTCHMM:
        try:
            params = QTCHMMParams.from_dict(json.loads(str(arrays[f"{prefix}params"])))
            hmm = cls(params)
            t = np.asarray(arrays[f"{prefix}transmat"], dtype=np.float64)
            e = np.asarray(arrays[f"{prefix}emissionprob"], dtype=np.float64)
            s = np.asarray(arrays[f"{prefix}startprob"], dtype=np.float64)
            history = [float(v) for v in arrays[f"{prefix}history"]]
            fitted = bool(arrays[f"{prefix}fitted"])
        except (KeyError, ValueError, TypeError, json.JSONDecodeError) as err:
            raise ValueError(f"QTC HMM file {source}: missing or malformed entry ({err})") from err
        k = hmm.n_states
        for name, arr, shape in (("transmat", t, (k, k)), ("emissionprob", e, (k, k)), ("startprob", s, (k,))):
            if arr.shape != shape or not np.isfinite(arr).all() or (arr < 0).any():
                raise ValueError(f"QTC HMM file {source}: {name} must be a finite, non-negative {shape} array")
            if not np.allclose(arr.sum(axis=-1), 1.0, atol=1e-8):
                raise ValueError(f"QTC HMM file {source}: {name} rows must sum to 1")
        hmm.transmat, hmm.emissionprob, hmm.startprob = t, e, s
        hmm.history_, hmm.fitted = history, fitted
        return hmm

    def save(self, path: str | Path) -> Path:
        """Write the model to ``path`` (``.npz``) atomically."""
        arrays = {"format": np.array(_FORMAT_HMM), **self.to_arrays()}
        _write_npz(path, arrays)
        return Path(path)

    @classmethod
    def load(cls, path: str | Path) -> QTCHMM:
        arrays = _read_npz(path, _FORMAT_HMM)
        return cls.from_arrays(arrays, source=str(path))


class QTCClassifier:
    """One :class:`QTCHMM` per behaviour label; a chain goes to the label whose model scores it highest."""

    def __init__(self, params: QTCHMMParams | str | None = None):
        self.params = _params(params)
        self.models: dict[Hashable, QTCHMM] = {}

    @property
    def labels(self) -> list:
        return list(self.models)

    def fit(self, chains_by_label: Mapping[Hashable, Iterable]) -> QTCClassifier:
        if not chains_by_label:
            raise ValueError("QTCClassifier.fit: no labels given")
        models = {}
        for label, chains in chains_by_label.items():
            if not isinstance(label, (str, int)) or isinstance(label, bool):
                raise ValueError(f"QTCClassifier: labels must be str or int (saved as JSON), got {label!r}")
            chains = list(chains)
            if not chains:
                raise ValueError(f"QTCClassifier.fit: label {label!r} has no chains")
            models[label] = QTCHMM(self.params).fit(chains)
        self.models = models
        return self

    def _check(self):
        if not self.models:
            raise ValueError("QTCClassifier: not fitted (no models)")

    def log_likelihoods(self, chain) -> dict:
        """``{label: log-likelihood}`` of one chain under each model."""
        self._check()
        return {label: m.log_likelihood(chain) for label, m in self.models.items()}

    def log_likelihood_matrix(self, chains: Iterable) -> np.ndarray:
        """``float64 (N, n_labels)``, columns in :attr:`labels` order."""
        self._check()
        chains = list(chains)
        return np.stack([m.score_many(chains) for m in self.models.values()], axis=1)

    def predict(self, chain):
        ll = self.log_likelihoods(chain)
        return max(ll, key=ll.get)

    def predict_many(self, chains: Iterable) -> list:
        ll = self.log_likelihood_matrix(chains)
        labels = self.labels
        return [labels[i] for i in np.argmax(ll, axis=1)]

    def save(self, path: str | Path) -> Path:
        """All models in one ``.npz``, written atomically."""
        self._check()
        arrays = {"format": np.array(_FORMAT_CLASSIFIER), "labels": np.array(json.dumps(self.labels)),
                  "params": np.array(json.dumps(asdict(self.params)))}
        for i, m in enumerate(self.models.values()):
            arrays.update(m.to_arrays(prefix=f"m{i}/"))
        _write_npz(path, arrays)
        return Path(path)

    @classmethod
    def load(cls, path: str | Path) -> QTCClassifier:
        arrays = _read_npz(path, _FORMAT_CLASSIFIER)
        try:
            labels = json.loads(str(arrays["labels"]))
            params = QTCHMMParams.from_dict(json.loads(str(arrays["params"])))
        except (KeyError, ValueError, TypeError) as err:
            raise ValueError(f"QTC classifier file {path}: missing or malformed labels/params ({err})") from err
        if not isinstance(labels, list) or not labels:
            raise ValueError(f"QTC classifier file {path}: labels must be a non-empty list")
        clf = cls(params)
        clf.models = {label: QTCHMM.from_arrays(arrays, prefix=f"m{i}/", source=str(path))
                      for i, label in enumerate(labels)}
        return clf


def _normalise_rows(m: np.ndarray) -> np.ndarray:
    s = m.sum(axis=1, keepdims=True)
    s[s == 0] = 1.0
    return m / s


def _restore_zero_rows(m: np.ndarray, previous: np.ndarray) -> None:
    zero = ~(m.sum(axis=1) > 0)
    m[zero] = previous[zero]


def _write_npz(path: str | Path, arrays: dict[str, np.ndarray]) -> None:
    buf = io.BytesIO()
    np.savez(buf, **arrays)
    data = buf.getvalue()
    atomic_write(path, lambda tmp: Path(tmp).write_bytes(data))


def _read_npz(path: str | Path, expected_format: str) -> dict[str, np.ndarray]:
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"QTC HMM file {path}: not found")
    try:
        with np.load(path, allow_pickle=False) as z:
            arrays = {k: z[k] for k in z.files}
    except Exception as err:  # zipfile.BadZipFile, ValueError, OSError, EOFError ...
        raise ValueError(f"QTC HMM file {path}: not a readable .npz file ({type(err).__name__}: {err})") from err
    fmt = str(arrays.get("format", ""))
    if fmt != expected_format:
        raise ValueError(f"QTC HMM file {path}: format {fmt or 'missing'!r}, expected {expected_format!r}")
    return arrays


class OnlineForward:
    """The forward recursion of every model of a :class:`QTCClassifier`, one QTC state at a time (online
    classification of an unfolding encounter, ``hriml-replay scenario=passby_online``).

    After :meth:`reset` the models have seen the start symbol; :meth:`push` adds QTC_C states;
    :meth:`prefix_log_likelihoods` is ``log P(start, s_1 .. s_n)`` per model (the chain so far, no end
    symbol), :meth:`log_likelihoods` adds the end symbol and equals ``QTCClassifier.log_likelihoods`` of
    the whole chain. All models are stepped together: ``(M, S)`` log-alphas.
    """

    def __init__(self, classifier: QTCClassifier):
        classifier._check()
        self.labels = classifier.labels
        models = list(classifier.models.values())
        self.n_symbols = models[0].params.n_symbols
        self.end = models[0].end
        with np.errstate(divide="ignore"):
            self._lt = np.log(np.stack([m.transmat for m in models]))  # (M, S, S)
            self._le = np.log(np.stack([m.emissionprob for m in models]))  # (M, S, K)
            self._ls = np.log(np.stack([m.startprob for m in models]))  # (M, S)
        self._start = models[0].start
        self.reset()

    def reset(self) -> None:
        self.alpha = self._ls + self._le[:, :, self._start]
        self.n = 0

    def _step(self, alpha: np.ndarray, symbol: int) -> np.ndarray:
        return logsumexp(alpha[:, :, None] + self._lt, axis=1) + self._le[:, :, symbol]

    def push(self, states) -> None:
        """Consume QTC states (indices or ``(n, 4)`` symbols; an empty array is a no-op)."""
        s = np.asarray(states)
        if s.size == 0:
            return
        for idx in chain_to_indices(s, self.n_symbols):
            self.alpha = self._step(self.alpha, int(idx) + 1)
            self.n += 1

    def prefix_log_likelihoods(self) -> np.ndarray:
        return logsumexp(self.alpha, axis=1)

    def log_likelihoods(self) -> np.ndarray:
        return logsumexp(self._step(self.alpha, self.end), axis=1)
