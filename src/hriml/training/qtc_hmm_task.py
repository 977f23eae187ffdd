"""``hriml-train task=qtc_hmm``: the pass-by experiment of seed 003 §III.

Six QTC_C HMMs, one per (side, timing) of a pass-by encounter (``left``/``right`` x ``early``/``mid``/``late``
circumvention, 500 ms apart), are trained by Baum-Welch (:class:`hriml.qsr.hmm.QTCClassifier`) on clean,
motion-capture-like *human-human* pass-bys (:func:`hriml.data.pedestrians.make_passby`, 2 mm per-sample
noise, ``mocap_jitter_m``), as the seed's models were. They then classify chains made from the *people tracker's
output* on simulated robot sensors (:mod:`hriml.sensing.people_detectors` ->
:class:`hriml.perception.people_tracker.PeopleTracker`) while a robot drives straight down a corridor and a person
circumvents it, as in the seed's trial. The side of an
encounter is the side of the most likely of the six models (``decide_side_by: max_model``) or of the larger
log-sum-exp over each side's three models (``sum``). Accuracy comes with a Clopper-Pearson 95 % interval.

Three test sets, each ``n_test_per_class`` per (side, timing): ``human_human`` (held-out clean chains: the
models' own domain), ``robot_human_truth`` (the robot trial's ground truth, no sensing: the domain shift
alone) and ``robot_human_tracked`` (the seed's figure: detectors + tracker; seed 78.57-85.71 %).

Chains: both agents' 2D trajectories are sampled on a common ``rate_hz`` grid and turned into QTC_C
states (k = the person, l = the other agent / the robot; :func:`hriml.qsr.qtc.qtc_states` with the
configured quantisation, validate and collapse). The tracked person is the confirmed track nearest the
robot, kept while it lives (:func:`hriml.perception.passby_tracking.follow_person`); frames without one are
skipped. The corridor and the trajectories' time grid are :mod:`hriml.data.passby_scene`'s.

``hriml-train task=qtc_hmm`` is :class:`hriml.training.tasks.QtcHmmTask`: :func:`run_passby_experiment` into the
run folder (and an MLflow run).
"""

from __future__ import annotations

import dataclasses
import json
import logging
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd
from scipy.special import logsumexp
from scipy.stats import binomtest

from hriml.data.passby_scene import corridor_clutter, resample, robot_pose_on, time_grid
from hriml.data.pedestrians import make_passby
from hriml.files import atomic_write_text
from hriml.perception.passby_tracking import default_tracker_config, detector_messages, follow_person, make_detectors
from hriml.perception.people_tracker import PeopleTracker, load_tracker_config
from hriml.qsr.hmm import PRESETS, QTCHMM, QTCClassifier
from hriml.qsr.hmm_draw import draw_hmm
from hriml.qsr.qtc import qtc_states

__all__ = ["SIDES", "TIMINGS", "LABELS", "TEST_SETS", "MOCAP_JITTER_M", "QTCSettings", "PassbySettings", "chain_of",
           "passby_chain", "tracked_chain", "clopper_pearson", "side_scores", "side_of", "score_set", "confusion",
           "run_passby_experiment"]

log = logging.getLogger("hriml.qtc_hmm")

SIDES = ("left", "right")
TIMINGS = ("early", "mid", "late")
LABELS = tuple(f"{s}_{t}" for s in SIDES for t in TIMINGS)
TEST_SETS = ("human_human", "robot_human_truth", "robot_human_tracked")
#: per-sample noise (m) of the human-human training pass-bys at 50 Hz: optical motion capture's millimetres. The
#: generator's default of 1 cm, i.i.d. per sample, makes the side symbols flicker while the lateral motion is below
#: it (training chains of ~51 states instead of ~7, HMMs that no longer show the two paths of the seed's Fig. 8).
MOCAP_JITTER_M = 0.002
_QTC_KEYS = {"rate_hz", "quantisation_threshold", "validate", "collapse"}
_KNOWN = {"preset", "n_train_per_class", "n_test_per_class", "baum_welch", "qtc", "tracker", "detectors",
          "decide_side_by", "corridor_clutter", "mocap_jitter_m"}


@dataclass(frozen=True)
class QTCSettings:
    """How trajectories become QTC_C chains."""

    rate_hz: float = 10.0
    quantisation_threshold: float = 0.01
    validate: bool = True
    collapse: bool = True

    @classmethod
    def from_dict(cls, d: dict | None) -> QTCSettings:
        d = dict(d or {})
        unknown = sorted(set(d) - _QTC_KEYS)
        if unknown:
            raise ValueError(f"qtc_hmm.qtc: unknown keys {unknown}; expected some of {sorted(_QTC_KEYS)}")
        s = cls(**d)
        if not s.rate_hz > 0:
            raise ValueError(f"qtc_hmm.qtc.rate_hz must be > 0, got {s.rate_hz!r}")
        return s


def chain_of(k: np.ndarray, l: np.ndarray, q: QTCSettings, timestamps: np.ndarray | None = None):  # noqa: E741
    """The QTC_C chain (:class:`hriml.qsr.qtc.QTCChain`) of two sampled trajectories."""
    return qtc_states(k, l, "qtcc", quantisation_threshold=q.quantisation_threshold, validate=q.validate,
                      collapse=q.collapse, timestamps=timestamps)


def passby_chain(pb, q: QTCSettings) -> np.ndarray:
    """QTC_C state indices of a pass-by's ground truth (k = person, l = other agent / robot)."""
    grid = time_grid(pb.t, q.rate_hz)
    return chain_of(resample(pb.t, pb.k, grid), resample(pb.t, pb.l, grid), q).indices()


def tracked_chain(pb, tracker_cfg, detectors, q: QTCSettings, seed: int,
                  clutter: np.ndarray) -> tuple[np.ndarray, dict]:
    """QTC_C indices of a robot-human pass-by as the robot perceives it (detectors -> tracker), and stats."""
    grid = time_grid(pb.t, q.rate_hz)
    robot = resample(pb.t, pb.l, grid)
    msgs = detector_messages(pb, detectors, clutter, seed)
    tracker = PeopleTracker(tracker_cfg)
    person = follow_person(tracker, grid, msgs, robot_pose_on(pb, grid))
    ok = np.isfinite(person[:, 0])
    truth = resample(pb.t, pb.k, grid)
    err = np.linalg.norm(person[ok] - truth[ok], axis=1)
    stats = {"tracked_share": float(ok.mean()), "position_error_m": float(err.mean()) if len(err) else np.nan,
             "messages": len(msgs)}
    if ok.sum() < 2:
        return np.zeros(0, dtype=np.int64), stats
    return chain_of(person[ok], robot[ok], q, timestamps=grid[ok]).indices(), stats


def clopper_pearson(k: int, n: int, level: float = 0.95) -> tuple[float, float]:
    """Exact binomial confidence interval of a proportion (scipy.stats.binomtest)."""
    if n == 0:
        return (np.nan, np.nan)
    ci = binomtest(int(k), int(n)).proportion_ci(confidence_level=level, method="exact")
    return float(ci.low), float(ci.high)


def side_scores(ll: np.ndarray, labels: list[str], how: str) -> np.ndarray:
    """Per chain, the score of each side in ``SIDES`` order, ``(N, 2)``, from log-likelihoods ``(N, M)`` of the
    models ``labels``: the side's best model (``max_model``) or the log-sum-exp over its models (``sum``)."""
    agg = {"max_model": np.max, "sum": logsumexp}.get(how)
    if agg is None:
        raise ValueError(f"qtc_hmm.decide_side_by: expected max_model or sum, got {how!r}")
    sides = np.array([lab.split("_")[0] for lab in labels])
    return np.stack([agg(ll[:, sides == s], axis=1) for s in SIDES], axis=1)


def side_of(ll: np.ndarray, labels: list[str], how: str) -> np.ndarray:
    """Decided side per chain from log-likelihoods ``(N, M)`` of the models ``labels``."""
    return np.array(SIDES)[np.argmax(side_scores(ll, labels, how), axis=1)]


def score_set(clf, chains: list[np.ndarray], truth: list[str], how: str) -> dict:
    """Side and 6-class accuracy of ``clf`` on ``chains`` with true classes ``truth``."""
    labels = list(clf.labels)
    ok = [len(c) > 0 for c in chains]
    ll = clf.log_likelihood_matrix([c for c, o in zip(chains, ok) if o]) if any(ok) else np.zeros((0, len(labels)))
    pred_cls = np.full(len(chains), "none", dtype=object)
    pred_side = np.full(len(chains), "none", dtype=object)
    if len(ll):
        pred_cls[np.array(ok)] = np.array(labels)[np.argmax(ll, axis=1)]
        pred_side[np.array(ok)] = side_of(ll, labels, how)
    true_side = np.array([c.split("_")[0] for c in truth])
    n = len(chains)
    k_side = int((pred_side == true_side).sum())
    lo, hi = clopper_pearson(k_side, n)
    timing = np.array([c.split("_")[1] for c in truth])
    per_timing = {tm: 100.0 * float(np.mean(pred_side[timing == tm] == true_side[timing == tm])) for tm in TIMINGS}
    return {"n": n, "no_chain": int(n - sum(ok)), "side_accuracy": 100.0 * k_side / max(n, 1),
            "side_ci_low": 100.0 * lo, "side_ci_high": 100.0 * hi,
            "class_accuracy": 100.0 * float(np.mean(pred_cls == np.array(truth, dtype=object))),
            **{f"side_accuracy_{tm}": v for tm, v in per_timing.items()},
            "pred_class": pred_cls.tolist(), "pred_side": pred_side.tolist()}


def confusion(truth: list[str], pred: list[str], labels) -> pd.DataFrame:
    cols = list(labels) + (["none"] if "none" in pred else [])
    C = pd.DataFrame(0, index=list(labels), columns=cols)
    for a, b in zip(truth, pred):
        C.loc[a, b] += 1
    return C


@dataclass(frozen=True)
class PassbySettings:
    """The checked ``qtc_hmm`` config of :func:`run_passby_experiment` (see ``conf/task/qtc_hmm.yaml``)."""

    preset: str
    params: object  # the HMMs' parameters: the preset's, with the configured Baum-Welch stop
    q: QTCSettings
    n_train: int
    n_test: int
    how: str
    tracker_cfg: object
    detectors: list
    jitter: float | None
    clutter: bool

    @classmethod
    def from_dict(cls, cfg_q: dict) -> PassbySettings:
        """Check ``cfg_q`` (one ``ValueError`` naming the first bad key) and fill in the defaults."""
        unknown = sorted(set(cfg_q) - _KNOWN)
        if unknown:
            raise ValueError(f"qtc_hmm: unknown keys {unknown}; expected some of {sorted(_KNOWN)}")
        preset = cfg_q.get("preset", "seed")
        if preset not in PRESETS:
            raise ValueError(f"qtc_hmm.preset: expected one of {sorted(PRESETS)}, got {preset!r}")
        q = QTCSettings.from_dict(cfg_q.get("qtc"))
        n_train, n_test = int(cfg_q.get("n_train_per_class", 175)), int(cfg_q.get("n_test_per_class", 25))
        if n_train < 1 or n_test < 1:
            raise ValueError("qtc_hmm.n_train_per_class and n_test_per_class must be >= 1")
        how = cfg_q.get("decide_side_by", "max_model")
        side_of(np.zeros((1, len(LABELS))), list(LABELS), how)  # validates `how` before the work
        tracker_cfg = load_tracker_config(cfg_q.get("tracker") or default_tracker_config())
        detectors = make_detectors(cfg_q.get("detectors") or ["leg_detector", "upper_body_detector"])
        return cls(preset, _hmm_params(preset, cfg_q.get("baum_welch")), q, n_train, n_test, how, tracker_cfg,
                   detectors, cfg_q.get("mocap_jitter_m", MOCAP_JITTER_M),  # None: the generator's default (1 cm)
                   bool(cfg_q.get("corridor_clutter", True)))


def _hmm_params(preset: str, baum_welch: dict | None):
    """The preset's HMM parameters with the Baum-Welch stop of ``baum_welch`` (``null`` values: the preset's)."""
    bw = {k: v for k, v in (baum_welch or {}).items() if v is not None}
    params = PRESETS[preset]
    if bw:
        bad = sorted(set(bw) - {"n_iter", "tol"})
        if bad:
            raise ValueError(f"qtc_hmm.baum_welch: unknown keys {bad}; expected n_iter, tol")
        params = dataclasses.replace(params, **bw)
    return params


def _train_classifier(st: PassbySettings, seed: int) -> tuple[QTCClassifier, dict, float, float]:
    """Six HMMs by Baum-Welch on clean human-human chains: ``(classifier, training chains, data s, fit s)``."""
    t0 = time.perf_counter()
    rng = np.random.default_rng([seed, 0])
    train = {lab: [passby_chain(make_passby(*lab.split("_"), rng, kind="human_human", jitter_m=st.jitter), st.q)
                   for _ in range(st.n_train)] for lab in LABELS}
    t_data = time.perf_counter() - t0
    t0 = time.perf_counter()
    clf = QTCClassifier(st.params)
    for lab in LABELS:  # QTCClassifier.fit, one model at a time to show progress
        t1 = time.perf_counter()
        clf.models[lab] = QTCHMM(st.params).fit(train[lab])
        log.info("qtc_hmm: model %s: %d EM steps on %d chains (mean length %.0f) in %.1f s", lab,
                 len(clf.models[lab].history_), st.n_train, np.mean([len(c) for c in train[lab]]),
                 time.perf_counter() - t1)
    return clf, train, t_data, time.perf_counter() - t0


def _test_sets(st: PassbySettings, seed: int) -> tuple[dict, list[dict], float]:
    """The three test sets ``{name: (chains, true classes)}``, the tracker's stats per encounter, the time (s)."""
    rng_hh = np.random.default_rng([seed, 1])
    rng_rh = np.random.default_rng([seed, 2])
    clutter = corridor_clutter(seed) if st.clutter else np.zeros((0, 2))
    sets = {s: ([], []) for s in TEST_SETS}
    track_stats = []
    t0 = time.perf_counter()
    for lab in LABELS:
        side, timing = lab.split("_")
        for _ in range(st.n_test):
            hh = make_passby(side, timing, rng_hh, kind="human_human", jitter_m=st.jitter)
            sets["human_human"][0].append(passby_chain(hh, st.q))
            rh = make_passby(side, timing, rng_rh, kind="robot_human")
            sets["robot_human_truth"][0].append(passby_chain(rh, st.q))
            chain, stats = tracked_chain(rh, st.tracker_cfg, st.detectors, st.q, seed=int(rng_rh.integers(2**31)),
                                         clutter=clutter)
            sets["robot_human_tracked"][0].append(chain)
            track_stats.append(stats)
            for s in TEST_SETS:
                sets[s][1].append(lab)
        log.info("qtc_hmm: test encounters %s done (%.0f s)", lab, time.perf_counter() - t0)
    return sets, track_stats, time.perf_counter() - t0


def _score_test_sets(clf: QTCClassifier, sets: dict, how: str, out_dir: Path) -> tuple[list[dict], dict]:
    """Score every test set; write its confusion tables; ``(results rows, metrics "<set>/<key>")``."""
    rows, metrics = [], {}
    for s in TEST_SETS:
        r = score_set(clf, *sets[s], how)
        rows.append({"test_set": s, **{k: v for k, v in r.items() if not k.startswith("pred_")},
                     "mean_chain_length": float(np.mean([len(c) for c in sets[s][0]]))})
        for k, v in rows[-1].items():
            if k != "test_set":
                metrics[f"{s}/{k}"] = v
        C = confusion(sets[s][1], r["pred_class"], LABELS)
        C.to_csv(out_dir / f"confusion_{s}.csv")
        atomic_write_text(out_dir / f"confusion_{s}.md", f"# Confusion ({s}): rows true, columns predicted\n\n"
                          + C.to_markdown() + "\n")
    return rows, metrics


def run_passby_experiment(cfg_q: dict, seed: int, out_dir: Path) -> dict:
    """Train the six HMMs and score the three test sets; write the run folder's files; return metrics."""
    st = PassbySettings.from_dict(cfg_q)
    out_dir = Path(out_dir)
    (out_dir / "figures").mkdir(parents=True, exist_ok=True)
    clf, train, t_data, t_fit = _train_classifier(st, seed)
    clf.save(out_dir / "qtc_hmm.npz")
    sets, track_stats, t_test = _test_sets(st, seed)
    rows, scores = _score_test_sets(clf, sets, st.how, out_dir)
    metrics = {"task": "qtc_hmm", "seed": int(seed), "preset": st.preset, "decide_side_by": st.how, **scores}
    df = pd.DataFrame(rows)
    df.to_csv(out_dir / "results.csv", index=False)
    atomic_write_text(out_dir / "results.md", _results_md(df, st.preset, st.n_train, st.n_test, st.how))
    metrics.update({"accuracy": metrics["robot_human_tracked/side_accuracy"],
                    "tracked_share": float(np.mean([s["tracked_share"] for s in track_stats])),
                    "tracked_position_error_m": float(np.nanmean([s["position_error_m"] for s in track_stats])),
                    "train_chain_length": float(np.mean([len(c) for v in train.values() for c in v])),
                    "data_time_s": t_data, "fit_time_s": t_fit, "test_time_s": t_test,
                    "classifier": str(out_dir / "qtc_hmm.npz")})
    for lab in ("left_mid", "right_mid"):
        draw_hmm(clf.models[lab], out_dir / "figures" / f"hmm_{lab}.png",
                 title=f"QTC_C HMM '{lab}' (transitions > 0.15; shading: expected occupancy)")
    atomic_write_text(out_dir / "metrics.json", json.dumps(metrics, indent=2, default=float))
    return metrics


def _results_md(df: pd.DataFrame, preset: str, n_train: int, n_test: int, how: str) -> str:
    show = df[["test_set", "n", "side_accuracy", "side_ci_low", "side_ci_high", "class_accuracy",
               "side_accuracy_early", "side_accuracy_mid", "side_accuracy_late", "no_chain", "mean_chain_length"]]
    return (f"# Pass-by classification (seed 003 §III): six QTC_C HMMs, preset `{preset}`\n\n"
            f"Trained on {n_train} clean human-human chains per model; {n_test} test encounters per (side, timing); "
            f"side decided by `{how}`. Accuracies in %, 95 % Clopper-Pearson interval on the side accuracy. "
            "Seed: 78.57-85.71 % on robot-human chains from its tracker.\n\n"
            + show.to_markdown(index=False, floatfmt=".2f") + "\n")
