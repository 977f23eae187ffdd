"""``hriml-bench passby-real``: seed 003's pass-by HMMs on real people (ETH / UCY; issue 18 item 4).

    OMP_NUM_THREADS=1 hriml-bench passby-real --data ../shared/data/pedestrians --out experiments/passby_real

**Encounters** (:mod:`hriml.data.encounters`, its rule unchanged): every scene file ``<scene>.txt`` of ``--data``
(default ``../shared/data/pedestrians``, the four ETH / UCY test files) is resampled to 10 Hz (PCHIP) and its
encounters extracted: two people whose distance has a local minimum within 2 m with a 1 m approach and
separation within 5 s. The experiment's population is the **opposite-direction** encounters (headings more
than 120 deg apart at the closest point; the issue's count). Labels are geometric: the passing side and the
circumvention's timing (``early`` / ``mid`` / ``late``, or ``none`` when the two were already going to pass
apart: no circumvention in the window), so side x timing has up to 8 classes. ``opposite_stepped`` is the subset
with a timing (6 classes, the generator's). Same-direction, crossing and standing encounters are *not* trained
on; the head-on models are applied to them in a second table (``directions``).

**Chains** (:data:`SOURCES`, ``--source``): ``annotated`` is QTC_C of the annotated positions on the encounter's
window, as ``hriml-train task=qtc_hmm`` makes chains (:class:`~hriml.training.qtc_hmm_task.QTCSettings`: 10 Hz,
quantisation 0.01 m, validated, collapsed). A later ``tracked`` source (simulated detectors and the people
tracker on the real people) is one more entry of :data:`SOURCES` with the same signature.

**Methods.** HMMs (:class:`~hriml.qsr.hmm.QTCClassifier`, one model per side x timing class of the training data,
Baum-Welch with the preset's values, ``seed`` and ``strands``); the side is the side of the most likely model
(``max_model``, the synthetic experiment's rule), the class the most likely model. ``hmm_<preset>`` scores the
whole window; ``hmm_<preset>_approach`` the states up to the closest point only (the forward recursion's prefix
likelihood, :class:`~hriml.qsr.hmm.OnlineForward`, as the online decision reads it), a prediction like the
rule's. Baselines: ``chance`` (the expected accuracy of a uniform guess among the training classes),
``majority`` (the training scenes' majority side / class applied to the test scene) and the sign-vote rule
(:func:`~hriml.data.encounters.side_vote`) in two settings: ``sign_vote_window_q0.01`` on the HMMs' own chain
(10 Hz, quantisation 0.01 m, the 5 s window) and ``sign_vote_approach_q0`` over the whole approach (every
state while both people are in the scene up to the closest point, quantisation 0, collapsed).

**Experiments.** ``loso``: train on three scenes, test on the fourth, every scene once (deterministic: the
Baum-Welch start is the preset's, no random draw). ``sim_to_real``: the six HMMs trained on the synthetic
generator as ``experiments/passby`` does (``_train_classifier``: 175 clean human-human pass-bys per class, 2 mm
noise at 50 Hz), tested on every real scene, one run per ``--seeds``; ``sim_to_sim`` the same models on the
generator's held-out human-human test split (``experiments/passby``'s first row). ``real_to_sim``: HMMs trained
on every real scene, tested on that synthetic split. Every setting is fixed before any test scene is seen
(nothing is tuned). Accuracy with Clopper-Pearson 95 % intervals per test scene and pooled over the
held-out scenes; confusion matrices (CSV + markdown, a figure). ``real_vs_generator`` measures both through the
same extraction (the generator's pass-bys sampled at the annotation rate, 2.5 Hz, and resampled like the real
ones).
"""

from __future__ import annotations

import argparse
import logging
import os
import time
from collections import Counter
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from hriml.data.encounters import Encounter, encounter_chain, extract_encounters, miss_distance, side_vote
from hriml.data.eth_ucy import ANNOTATION_RATE_HZ, Trajectory, read_eth_ucy, resample_trajectory
from hriml.data.passby_scene import resample, time_grid
from hriml.data.pedestrians import make_passby
from hriml.files import atomic_write_text
from hriml.machine import cpu_model
from hriml.qsr.hmm import PRESETS, QTCHMM, OnlineForward, QTCClassifier
from hriml.qsr.qtc import QTCChain, qtc_states
from hriml.tables import new_figure, save_figure, write_table
from hriml.training.qtc_hmm_task import (
    LABELS,
    MOCAP_JITTER_M,
    SIDES,
    PassbySettings,
    QTCSettings,
    _train_classifier,  # experiments/passby's synthetic training, reused as it is
    chain_of,
    clopper_pearson,
    confusion,
    side_of,
    side_scores,
)

__all__ = ["DEFAULT_DATA", "Q", "PRESET_NAMES", "RULES", "POPULATIONS", "SOURCES", "Sample", "Scene", "Decisions",
           "Fold", "load_scenes", "annotated_chain", "whole_approach_chain", "real_samples", "synthetic_samples",
           "loso_splits", "majority", "fit_hmms", "hmm_decisions", "fold_rows", "pooled_rows", "run_loso",
           "run_sim", "run_real_to_sim", "encounter_stats", "generator_encounters", "main"]

log = logging.getLogger("hriml.passby_real")

DEFAULT_DATA = "../shared/data/pedestrians"
Q = QTCSettings()  # 10 Hz, 0.01 m, validated, collapsed: experiments/passby's chains, fixed a priori
Q_WHOLE_APPROACH = 0.0  # the second rule setting's quantisation (m)
PRESET_NAMES = ("seed", "strands")
DECIDE_SIDE_BY = "max_model"
RULES = ("sign_vote_window_q0.01", "sign_vote_approach_q0")
TASKS = ("side", "side_timing")
#: population -> (which samples, the tasks scored on it)
POPULATIONS: dict[str, tuple[Callable, tuple[str, ...]]] = {
    "opposite": (lambda s: s.direction == "opposite", TASKS),
    "opposite_stepped": (lambda s: s.direction == "opposite" and s.timing != "none", ("side_timing",)),
    "same": (lambda s: s.direction == "same", ("side",)),
    "crossing": (lambda s: s.direction == "crossing", ("side",)),
    "standing": (lambda s: s.direction == "standing", ("side",)),
}
MAIN_POPULATIONS = ("opposite", "opposite_stepped")
SYNTHETIC = "synthetic"
POOLED = "pooled"


# ---------------------------------------------------------------------------------------------------------
# Samples: one encounter as the experiment sees it
# ---------------------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Scene:
    """A scene's resampled trajectories (``world`` frame) and its encounters (every direction)."""

    name: str
    trajectories: dict[int, Trajectory]
    encounters: list[Encounter]


@dataclass(frozen=True)
class Sample:
    """One encounter: labels, the QTC_C chain (state indices) and the rules' votes.

    ``n_approach``: how many of the chain's first states are stamped at or before the closest point.
    """

    scene: str
    direction: str
    side: str
    timing: str
    chain: np.ndarray
    n_approach: int
    votes: dict = field(default_factory=dict)

    @property
    def cls(self) -> str:
        return f"{self.side}_{self.timing}"


def load_scenes(data: Path, names: Sequence[str] | None = None) -> list[Scene]:
    """Every ``<name>.txt`` of ``data`` (default: every ``*.txt`` but a ``LICENSE*`` one, sorted) read, resampled
    to ``Q.rate_hz``, and its encounters extracted (the default rule of
    :func:`~hriml.data.encounters.extract_encounters`)."""
    data = Path(data)
    paths = ([data / f"{n}.txt" for n in names] if names else
             sorted(p for p in data.glob("*.txt") if not p.name.upper().startswith("LICENSE")))
    missing = [str(p) for p in paths if not p.is_file()]
    if missing or not paths:
        raise FileNotFoundError(f"passby-real: no scene file {missing or str(data / '*.txt')}; --data must be a "
                                f"folder of ETH / UCY files such as {DEFAULT_DATA}")
    scenes = []
    for p in paths:
        rec = read_eth_ucy(p)
        traj = rec.resampled(Q.rate_hz)
        scenes.append(Scene(rec.scene, traj, extract_encounters(traj, Q.rate_hz, scene=rec.scene)))
        log.info("passby-real: %s: %d encounters (%s)", rec.scene, len(scenes[-1].encounters),
                 dict(Counter(e.direction for e in scenes[-1].encounters)))
    return scenes


def annotated_chain(enc: Encounter, scene: Scene, q: QTCSettings) -> QTCChain | None:
    """Source ``annotated``: QTC_C of the annotated positions on the encounter's window."""
    return encounter_chain(enc, quantisation_threshold=q.quantisation_threshold, validate=q.validate,
                           collapse=q.collapse)


#: chain source -> ``f(encounter, scene, q) -> QTCChain | None`` (``None``: no chain; the HMMs then tie). A
#: ``tracked`` source simulates detectors on ``scene.trajectories``, tracks them, matches the tracks to
#: ``enc.person_k`` / ``person_l`` and returns ``encounter_chain(enc, tracks, ...)``.
SOURCES: dict[str, Callable[[Encounter, Scene, QTCSettings], QTCChain | None]] = {"annotated": annotated_chain}


def whole_approach_chain(enc: Encounter, trajectories: dict[int, Trajectory],
                         quantisation_threshold: float = Q_WHOLE_APPROACH) -> QTCChain:
    """QTC_C (collapsed, validated) of the two people over the whole approach: every grid time both are present
    without a break, from the start of that run up to the closest point (annotated positions)."""
    a, b = trajectories[enc.person_k], trajectories[enc.person_l]
    common, ia, ib = np.intersect1d(np.round(a.t * enc.rate_hz).astype(np.int64),
                                    np.round(b.t * enc.rate_hz).astype(np.int64), return_indices=True)
    c = int(np.searchsorted(common, round(enc.t_closest * enc.rate_hz)))
    breaks = np.flatnonzero(np.diff(common[: c + 1]) != 1)
    run = slice(int(breaks[-1]) + 1 if breaks.size else 0, c + 1)
    return qtc_states(a.xy[ia[run]], b.xy[ib[run]], "qtcc", quantisation_threshold=quantisation_threshold,
                      timestamps=common[run] / enc.rate_hz)


def _sample(scene: str, direction: str, side: str, timing: str, chain: QTCChain | None, t_closest: float,
            whole: QTCChain | None) -> Sample:
    idx = chain.indices() if chain is not None else np.zeros(0, dtype=np.int64)
    n_approach = int((chain.timestamps <= t_closest + 1e-9).sum()) if chain is not None else 0
    votes = {RULES[0]: side_vote(chain, t_closest), RULES[1]: side_vote(whole, t_closest)}
    return Sample(scene, direction, side, timing, idx, n_approach, votes)


def real_samples(scenes: list[Scene], source: str = "annotated", q: QTCSettings = Q) -> list[Sample]:
    """Every encounter with a side (``"none"``: exactly level, left out) of every scene, chains from ``source``."""
    make = SOURCES[source]
    return [_sample(sc.name, e.direction, e.side, e.timing, make(e, sc, q), e.t_closest,
                    whole_approach_chain(e, sc.trajectories))
            for sc in scenes for e in sc.encounters if e.side != "none"]


def synthetic_samples(seed: int, n_per_class: int, q: QTCSettings = Q) -> list[Sample]:
    """The generator's held-out human-human test split of ``experiments/passby`` (the draws of
    ``qtc_hmm_task._test_sets``' ``human_human`` set: generator ``[seed, 1]``, ``n_per_class`` per class)."""
    rng = np.random.default_rng([seed, 1])
    out = []
    for lab in LABELS:
        side, timing = lab.split("_")
        for _ in range(n_per_class):
            pb = make_passby(side, timing, rng, kind="human_human", jitter_m=MOCAP_JITTER_M)
            grid = time_grid(pb.t, q.rate_hz)
            k, l = resample(pb.t, pb.k, grid), resample(pb.t, pb.l, grid)  # noqa: E741
            whole = chain_of(k, l, QTCSettings(q.rate_hz, Q_WHOLE_APPROACH), timestamps=grid)
            out.append(_sample(SYNTHETIC, "opposite", side, timing, chain_of(k, l, q, timestamps=grid),
                               pb.t_closest, whole))
    return out


# ---------------------------------------------------------------------------------------------------------
# Splits, baselines, HMMs
# ---------------------------------------------------------------------------------------------------------


def loso_splits(samples: list[Sample]) -> list[tuple[str, list[Sample], list[Sample]]]:
    """``(test scene, training samples, test samples)`` for every scene once: train on every other scene."""
    scenes = list(dict.fromkeys(s.scene for s in samples))
    return [(sc, [s for s in samples if s.scene != sc], [s for s in samples if s.scene == sc]) for sc in scenes]


def majority(labels: Sequence[str]) -> str:
    """The most frequent label (ties: the first in sorted order); ``"none"`` for no labels."""
    if not labels:
        return "none"
    counts = Counter(labels)
    return max(sorted(counts), key=lambda lab: counts[lab])


def fit_hmms(samples: list[Sample], preset: str, what: str) -> QTCClassifier:
    """One HMM (``PRESETS[preset]``) per side x timing class of ``samples``, Baum-Welch, one at a time (progress)."""
    by_class: dict[str, list[np.ndarray]] = {}
    for s in samples:
        if len(s.chain):
            by_class.setdefault(s.cls, []).append(s.chain)
    missing = set(SIDES) - {lab.split("_")[0] for lab in by_class}
    if missing:
        raise ValueError(f"passby-real: {what}: no training encounter on side(s) {sorted(missing)}")
    clf = QTCClassifier(PRESETS[preset])
    t0 = time.perf_counter()
    for lab in sorted(by_class, key=_label_order):
        clf.models[lab] = QTCHMM(PRESETS[preset]).fit(by_class[lab])
        log.info("passby-real: %s, preset %s: model %s on %d chains (%d EM steps), %.0f s", what, preset, lab,
                 len(by_class[lab]), len(clf.models[lab].history_), time.perf_counter() - t0)
    return clf


@dataclass(frozen=True)
class Decisions:
    """Per test sample: the decided side, the decided class (``None``: the method has none) and whether the
    decision was a tie (broken by the first in order, as ``argmax`` does)."""

    side: np.ndarray
    side_tie: np.ndarray
    cls: np.ndarray | None = None
    cls_tie: np.ndarray | None = None


def _decide(ll: np.ndarray, labels: list[str]) -> Decisions:
    top2 = np.sort(ll, axis=1)[:, -2:]
    sides = side_scores(ll, labels, DECIDE_SIDE_BY)
    return Decisions(side=side_of(ll, labels, DECIDE_SIDE_BY), side_tie=sides[:, 0] == sides[:, 1],
                     cls=np.array(labels, dtype=object)[np.argmax(ll, axis=1)], cls_tie=top2[:, 0] == top2[:, 1])


def hmm_decisions(clf: QTCClassifier, samples: list[Sample]) -> tuple[Decisions, Decisions]:
    """``(whole window, approach only)`` decisions: one forward pass per chain; the prefix up to the closest
    point gives the approach's likelihoods (no end symbol), the whole chain with the end symbol the other."""
    fw = OnlineForward(clf)
    whole, approach = np.zeros((len(samples), len(fw.labels))), np.zeros((len(samples), len(fw.labels)))
    for i, s in enumerate(samples):
        fw.reset()
        fw.push(s.chain[: s.n_approach])
        approach[i] = fw.prefix_log_likelihoods()
        fw.push(s.chain[s.n_approach:])
        whole[i] = fw.log_likelihoods()
    return _decide(whole, fw.labels), _decide(approach, fw.labels)


def _rule_decisions(samples: list[Sample]) -> dict[str, tuple[str, Decisions]]:
    """The sign-vote rule's sides (``method -> ("", Decisions)``): no class, a zero vote is a tie."""
    out = {}
    for rule in RULES:
        side = np.array([s.votes[rule] for s in samples], dtype=object)
        out[rule] = ("", Decisions(side=side, side_tie=side == "none"))
    return out


# ---------------------------------------------------------------------------------------------------------
# Folds and their rows
# ---------------------------------------------------------------------------------------------------------


@dataclass
class Fold:
    """One train / test split and every method's decisions on its test samples (``method -> (preset,
    Decisions)``). ``baselines``: add majority and chance rows (not for the generator's balanced training)."""

    experiment: str
    train_name: str
    test_name: str
    seed: int | None
    train: list[Sample]
    test: list[Sample]
    decisions: dict[str, tuple[str, Decisions]] = field(default_factory=dict)
    baselines: bool = True


def _truth(samples: list[Sample], task: str) -> np.ndarray:
    return np.array([s.side if task == "side" else s.cls for s in samples], dtype=object)


def _row(fold: Fold, population: str, task: str, method: str, preset: str, truth: np.ndarray,
         pred: np.ndarray | None, tie: np.ndarray | None, chance_k: int = 0) -> dict:
    n = len(truth)
    correct = n / chance_k if chance_k else float((pred == truth).sum())
    return {"experiment": fold.experiment, "train": fold.train_name, "test_scene": fold.test_name,
            "population": population, "task": task, "method": method, "preset": preset,
            "seed": -1 if fold.seed is None else fold.seed, "n": n, "correct": correct,
            "ties": 0 if tie is None else int(tie.sum())}


def _baseline_rows(fold: Fold, population: str, task: str, train: list[Sample], truth: np.ndarray) -> list[dict]:
    labels = _truth(train, task)
    maj = np.full(len(truth), majority(list(labels)), dtype=object)
    return [_row(fold, population, task, "chance", "", truth, None, None, chance_k=max(len(set(labels)), 1)),
            _row(fold, population, task, "majority", "", truth, maj, None)]


def fold_rows(fold: Fold, populations: Sequence[str]) -> list[dict]:
    """Counts (n, correct, ties) of every method, task and population of one fold (the test scene alone)."""
    rows = []
    for pop in populations:
        keep, tasks = POPULATIONS[pop]
        mask = np.array([keep(s) for s in fold.test], dtype=bool)
        train = [s for s in fold.train if keep(s)]
        test = [s for s, m in zip(fold.test, mask) if m]
        for task in tasks:
            truth = _truth(test, task)
            if fold.baselines:
                rows += _baseline_rows(fold, pop, task, train, truth)
            for method, (preset, d) in fold.decisions.items():
                pred, tie = (d.side, d.side_tie) if task == "side" else (d.cls, d.cls_tie)
                if pred is not None:
                    rows.append(_row(fold, pop, task, method, preset, truth, pred[mask], tie[mask]))
    return rows


def _with_intervals(df: pd.DataFrame) -> pd.DataFrame:
    """Accuracy (%) and its Clopper-Pearson 95 % interval; none for ``chance`` (an expectation, not a draw)."""
    df = df.copy()
    df["accuracy"] = 100.0 * df["correct"] / df["n"].where(df["n"] > 0)
    ci = [clopper_pearson(int(round(c)), int(n)) if m != "chance" else (np.nan, np.nan)
          for c, n, m in zip(df["correct"], df["n"], df["method"])]
    df["ci_low"] = [100.0 * lo for lo, _ in ci]
    df["ci_high"] = [100.0 * hi for _, hi in ci]
    return df


def pooled_rows(df: pd.DataFrame) -> pd.DataFrame:
    """Per (experiment, population, task, method, preset, seed): the counts summed over the test scenes."""
    keys = ["experiment", "population", "task", "method", "preset", "seed"]
    real = df[df["test_scene"] != SYNTHETIC]
    pooled = real.groupby(keys, as_index=False, sort=False)[["n", "correct", "ties"]].sum()
    pooled["train"] = real.groupby(keys, sort=False)["train"].agg(lambda t: t.iloc[0] if t.nunique() == 1
                                                                  else "the other scenes").values
    pooled["test_scene"] = POOLED
    return pooled[df.columns]


# ---------------------------------------------------------------------------------------------------------
# Experiments
# ---------------------------------------------------------------------------------------------------------


def _add_hmms(fold: Fold, clf: QTCClassifier, preset: str) -> None:
    whole, approach = hmm_decisions(clf, fold.test)
    fold.decisions[f"hmm_{preset}"] = (preset, whole)
    fold.decisions[f"hmm_{preset}_approach"] = (preset, approach)


def run_loso(samples: list[Sample], presets: Sequence[str]) -> list[Fold]:
    """Leave one scene out: HMMs on the other scenes' opposite-direction encounters, every method on the test scene."""
    folds = []
    for test_scene, train, test in loso_splits(samples):
        fold = Fold("loso", "+".join(dict.fromkeys(s.scene for s in train)), test_scene, None, train, test,
                    _rule_decisions(test))
        for preset in presets:
            clf = fit_hmms([s for s in train if s.direction == "opposite"], preset, f"loso, test {test_scene}")
            _add_hmms(fold, clf, preset)
        folds.append(fold)
    return folds


def _synthetic_classifier(preset: str, seed: int, n_train: int) -> QTCClassifier:
    st = PassbySettings.from_dict({"preset": preset, "n_train_per_class": n_train, "qtc": vars(Q)})
    t0 = time.perf_counter()
    clf = _train_classifier(st, seed)[0]
    log.info("passby-real: generator, preset %s, seed %d: six HMMs in %.0f s", preset, seed, time.perf_counter() - t0)
    return clf


def run_sim(real: list[Sample], presets: Sequence[str], seeds: Sequence[int], n_train: int,
            n_test: int) -> list[Fold]:
    """``sim_to_real`` (generator-trained HMMs on every real scene) and ``sim_to_sim`` (on the generator's test
    split), one run per seed."""
    scenes = list(dict.fromkeys(s.scene for s in real))
    opposite = [s for s in real if s.direction == "opposite"]  # the populations scored outside loso
    folds = []
    for seed in seeds:
        synth = synthetic_samples(seed, n_test)
        tests = [("sim_to_real", sc, [s for s in opposite if s.scene == sc]) for sc in scenes]
        tests.append(("sim_to_sim", SYNTHETIC, synth))
        seed_folds = [Fold(exp, "generator", sc, seed, [], test, {}, baselines=False) for exp, sc, test in tests]
        for preset in presets:
            clf = _synthetic_classifier(preset, seed, n_train)
            for fold in seed_folds:
                _add_hmms(fold, clf, preset)
        folds += seed_folds
    return folds


def run_real_to_sim(real: list[Sample], presets: Sequence[str], seeds: Sequence[int], n_test: int) -> list[Fold]:
    """HMMs on every real scene's opposite-direction encounters, tested on the generator's test split per seed."""
    train = [s for s in real if s.direction == "opposite"]
    clfs = {p: fit_hmms(train, p, "real_to_sim (all real scenes)") for p in presets}
    folds = []
    for seed in seeds:
        synth = synthetic_samples(seed, n_test)
        fold = Fold("real_to_sim", "all real scenes", SYNTHETIC, seed, train, synth, _rule_decisions(synth))
        for preset, clf in clfs.items():
            _add_hmms(fold, clf, preset)
        folds.append(fold)
    return folds


def results_table(folds: list[Fold]) -> pd.DataFrame:
    """Every fold's rows and the pooled rows, with accuracy and intervals."""
    rows = []
    for f in folds:
        rows += fold_rows(f, list(POPULATIONS) if f.experiment == "loso" else MAIN_POPULATIONS)
    df = pd.DataFrame(rows)
    return _with_intervals(pd.concat([df, pooled_rows(df)], ignore_index=True))


# ---------------------------------------------------------------------------------------------------------
# Confusions
# ---------------------------------------------------------------------------------------------------------


def pooled_confusion(folds: list[Fold], experiment: str, method: str, task: str,
                     seed: int | None = None) -> pd.DataFrame:
    """Rows true, columns predicted, over every fold of ``experiment`` (and ``seed``), opposite-direction encounters."""
    truth, pred = [], []
    for f in folds:
        if f.experiment != experiment or (seed is not None and f.seed != seed) or method not in f.decisions:
            continue
        d = f.decisions[method][1]
        mask = np.array([s.direction == "opposite" for s in f.test], dtype=bool)
        truth += list(_truth(f.test, task)[mask])
        pred += list((d.side if task == "side" else d.cls)[mask])
    labels = sorted(set(truth) | set(pred), key=_label_order)
    return confusion(truth, pred, labels)


def _label_order(label: str) -> tuple:
    side, _, timing = label.partition("_")
    timings = ("early", "mid", "late", "none")
    return (SIDES.index(side) if side in SIDES else 9, timings.index(timing) if timing in timings else -1)


def write_confusions(folds: list[Fold], out: Path, presets: Sequence[str], seed: int) -> dict[str, pd.DataFrame]:
    """``confusion_<experiment>_<method>_<task>.csv`` / ``.md`` for the HMMs; returns them by stem."""
    wanted = [("loso", None), ("sim_to_real", seed), ("real_to_sim", seed)]
    out_c = {}
    for exp, sd in wanted:
        for preset in presets:
            for task in TASKS:
                C = pooled_confusion(folds, exp, f"hmm_{preset}", task, sd)
                stem = f"confusion_{exp}_hmm_{preset}_{task}"
                C.to_csv(out / f"{stem}.csv")
                where = "pooled over the held-out scenes" if exp != "real_to_sim" else "the generator's test split"
                atomic_write_text(out / f"{stem}.md", f"# Confusion, {exp}, hmm_{preset}, {task} ({where}"
                                  + (f", seed {sd}" if sd is not None else "")
                                  + "): rows true, columns predicted\n\n" + C.to_markdown() + "\n")
                out_c[stem] = C
    return out_c


# ---------------------------------------------------------------------------------------------------------
# Real people vs the generator
# ---------------------------------------------------------------------------------------------------------


def generator_encounters(seed: int, n_per_class: int) -> list[Encounter]:
    """The generator's human-human pass-bys (2 mm noise, as trained on) sampled at the annotation rate (2.5 Hz),
    resampled to ``Q.rate_hz`` and extracted like the real scenes."""
    rng = np.random.default_rng([seed, 7])
    out = []
    for lab in LABELS:
        for _ in range(n_per_class):
            pb = make_passby(*lab.split("_"), rng, kind="human_human", jitter_m=MOCAP_JITTER_M)
            step = max(1, int(round(pb.fps / ANNOTATION_RATE_HZ)))
            tr = {p: resample_trajectory(Trajectory(p, pb.t[::step], xy[::step]), Q.rate_hz)
                  for p, xy in ((1, pb.k), (2, pb.l))}
            out += extract_encounters(tr, Q.rate_hz, scene=SYNTHETIC)
    return out


def _encounter_measures(e: Encounter) -> dict:
    c = int(np.argmin(np.abs(e.t - e.t_closest)))
    sign = 1.0 if e.side == "left" else -1.0
    m0 = sign * float(miss_distance(e.k[0], e.l[0], e.velocity_k[0], e.velocity_l[0]))
    return {"speed_m_s": 0.5 * (np.hypot(*e.velocity_k[c]) + np.hypot(*e.velocity_l[c])),
            "min_distance_m": e.min_distance, "initial_miss_m": m0, "correction_m": e.min_distance - m0,
            "lead_s": e.lead_s, "no_step": e.timing == "none", "window_before_s": e.t_closest - e.t[0]}


def encounter_stats(encs: list[Encounter], name: str) -> dict:
    """Speeds, distances, course correction, lead of the side step and the share without one (opposite only)."""
    m = pd.DataFrame([_encounter_measures(e) for e in encs if e.direction == "opposite"])
    out = {"encounters": name, "n": len(m)}
    for col in ("speed_m_s", "min_distance_m", "initial_miss_m", "correction_m", "lead_s"):
        v = m[col].dropna().to_numpy(float) if len(m) else np.zeros(0)
        p10, p50, p90 = np.percentile(v, [10, 50, 90]) if len(v) else (np.nan,) * 3
        out.update({f"{col}_p10": p10, f"{col}_median": p50, f"{col}_p90": p90})
    out["no_step_pct"] = 100.0 * float(m["no_step"].mean()) if len(m) else np.nan
    out["closer_pct"] = 100.0 * float((m["correction_m"] < 0).mean()) if len(m) else np.nan
    timings = Counter(e.timing for e in encs if e.direction == "opposite")
    out.update({f"{t}_pct": 100.0 * timings[t] / max(len(m), 1) for t in ("early", "mid", "late")})
    return out


def real_vs_generator(scenes: list[Scene], seed: int, n_per_class: int) -> tuple[pd.DataFrame, dict]:
    """The measures per real scene, pooled over them and on the generator; also the raw measures (figure)."""
    gen = generator_encounters(seed, n_per_class)
    real = [e for sc in scenes for e in sc.encounters]
    rows = [encounter_stats(sc.encounters, sc.name) for sc in scenes]
    rows += [encounter_stats(real, "real, pooled"), encounter_stats(gen, "generator (human-human)")]
    raw = {"real": pd.DataFrame([_encounter_measures(e) for e in real if e.direction == "opposite"]),
           "generator": pd.DataFrame([_encounter_measures(e) for e in gen if e.direction == "opposite"])}
    return pd.DataFrame(rows), raw


# ---------------------------------------------------------------------------------------------------------
# Figures
# ---------------------------------------------------------------------------------------------------------

#: the accuracy figure's methods and their colours (the same in both panels)
_FIG_METHODS = {"majority": "0.6", "sign_vote_approach_q0": "tab:olive", "sign_vote_window_q0.01": "tab:green",
                "hmm_seed_approach": "tab:cyan", "hmm_seed": "tab:blue", "hmm_strands_approach": "tab:pink",
                "hmm_strands": "tab:red"}


def _bars(ax, d: pd.DataFrame, scenes: list[str], methods: list[str]) -> None:
    width = 0.84 / max(len(methods), 1)
    for i, m in enumerate(methods):
        r = d[d["method"] == m].set_index("test_scene").reindex(scenes)
        x = np.arange(len(scenes)) + (i - (len(methods) - 1) / 2) * width
        err = np.vstack([r["accuracy"] - r["ci_low"], r["ci_high"] - r["accuracy"]])
        ax.bar(x, r["accuracy"], width, yerr=err, capsize=1.5, color=_FIG_METHODS[m], label=m)
    ax.set_xticks(np.arange(len(scenes)), scenes, rotation=15)
    ax.grid(axis="y", alpha=0.3)


def plot_accuracy(df: pd.DataFrame, path: Path) -> None:
    """Leave-one-scene-out accuracy per held-out scene and pooled, with the 95 % intervals, side and side x timing."""
    fig = new_figure((13, 5.2))
    axes = fig.subplots(1, 2, sharey=True)
    for ax, task in zip(axes, TASKS):
        d = select(df, "loso", "opposite", task)
        methods = [m for m in _FIG_METHODS if (d["method"] == m).any()]
        _bars(ax, d, list(dict.fromkeys(d["test_scene"])), methods)
        ax.set_title(f"{'side' if task == 'side' else 'side x timing'} on the held-out scene (trained on the others)",
                     fontsize=10)
    axes[0].set_ylabel("accuracy (%), 95 % Clopper-Pearson interval")
    axes[0].axhline(95, color="k", ls=":", lw=1)
    handles, labels = axes[0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", ncol=len(labels), fontsize=8, frameon=False)
    fig.subplots_adjust(bottom=0.2)
    save_figure(fig, path, dpi=110, bbox_inches="tight")


def plot_confusions(confusions: dict[str, pd.DataFrame], presets: Sequence[str], path: Path) -> None:
    """The pooled leave-one-scene-out side x timing confusions, one panel per preset (row-normalised shading)."""
    fig = new_figure((6.5 * len(presets), 5.6))
    axes = np.atleast_1d(fig.subplots(1, len(presets)))
    for ax, preset in zip(axes, presets):
        C = confusions[f"confusion_loso_hmm_{preset}_side_timing"]
        frac = C.to_numpy(float) / np.maximum(C.to_numpy(float).sum(axis=1, keepdims=True), 1)
        ax.imshow(frac, cmap="Blues", vmin=0, vmax=1)
        for (i, j), v in np.ndenumerate(C.to_numpy()):
            ax.text(j, i, str(v), ha="center", va="center", fontsize=7, color="k" if frac[i, j] < 0.6 else "w")
        ax.set_xticks(range(C.shape[1]), C.columns, rotation=60, fontsize=7)
        ax.set_yticks(range(C.shape[0]), C.index, fontsize=7)
        ax.set_xlabel("predicted")
        ax.set_ylabel("true")
        ax.set_title(f"hmm_{preset}, leave one scene out, pooled", fontsize=9)
    save_figure(fig, path, dpi=110, bbox_inches="tight")


def plot_real_vs_generator(raw: dict[str, pd.DataFrame], path: Path) -> None:
    """Histograms of the measures, real opposite-direction encounters vs the generator's."""
    cols = [("speed_m_s", "speed at the closest point (m/s)"), ("min_distance_m", "closest distance (m)"),
            ("correction_m", "course correction: closest distance - initial miss (m)"),
            ("lead_s", "lead of the side step before the closest point (s)")]
    fig = new_figure((14, 3.4))
    for ax, (col, label) in zip(fig.subplots(1, len(cols)), cols):
        vals = [raw[k][col].dropna().to_numpy() for k in ("real", "generator")]
        bins = np.histogram_bin_edges(np.concatenate(vals), bins=30)
        for v, name in zip(vals, ("real", "generator")):
            ax.hist(v, bins=bins, density=True, alpha=0.5, label=f"{name} (n={len(v)})")
        ax.set_xlabel(label, fontsize=8)
    fig.axes[0].legend(fontsize=8)
    save_figure(fig, path, dpi=110, bbox_inches="tight")


# ---------------------------------------------------------------------------------------------------------
# Tables and README
# ---------------------------------------------------------------------------------------------------------


def _fmt(r: pd.Series) -> str:
    if not np.isfinite(r["accuracy"]):
        return "-"
    if not np.isfinite(r["ci_low"]):
        return f"{r['accuracy']:.1f}"
    return f"{r['accuracy']:.1f} ({r['ci_low']:.1f}-{r['ci_high']:.1f})"


def select(df: pd.DataFrame, experiment: str, population: str | Sequence[str], task: str) -> pd.DataFrame:
    """The rows of one experiment, population(s) and task."""
    pops = [population] if isinstance(population, str) else list(population)
    return df[(df["experiment"] == experiment) & df["population"].isin(pops) & (df["task"] == task)]


def wide_table(d: pd.DataFrame, columns: str = "test_scene") -> pd.DataFrame:
    """Methods as rows, one column per value of ``columns`` (test scene, population or seed) with its n:
    "accuracy (interval)" cells; ``ties``: the pooled row's (by test scene), else summed over the columns."""
    if d.empty:
        return pd.DataFrame()
    cells = d.assign(cell=d.apply(_fmt, axis=1))
    wide = cells.pivot_table(index="method", columns=columns, values="cell", aggfunc="first", sort=False)
    wide = wide[list(dict.fromkeys(d[columns]))]
    n = d.groupby(columns, sort=False)["n"].first()
    wide.columns = [f"{'seed ' if columns == 'seed' else ''}{c} (n={n[c]})" for c in wide.columns]
    if columns == "test_scene":
        at = POOLED if (d["test_scene"] == POOLED).any() else d["test_scene"].iloc[0]
        ties = d[d["test_scene"] == at].set_index("method")["ties"]
    else:
        ties = d.groupby("method", sort=False)["ties"].sum()
    wide["ties"] = ties.reindex(wide.index).fillna(0).astype(int)
    return wide.reset_index()


def _md(df: pd.DataFrame) -> str:
    return df.to_markdown(index=False, disable_numparse=True) if len(df) else "(none)"


_NOTES = ["cells: accuracy % (Clopper-Pearson 95 % interval); chance is an expectation (no interval); pooled: the "
          "held-out scenes' counts summed (encounters treated as independent, though one person meets several)",
          "ties: decisions where the best scores were equal (broken by the first in order, so 'left' / 'left_early'); "
          "for the rule, a zero vote (counted wrong)"]


def _write_loso_tables(df: pd.DataFrame, out: Path, tables: dict) -> None:
    for pop, task in (("opposite", "side"), ("opposite", "side_timing"), ("opposite_stepped", "side_timing")):
        stem = f"loso_{pop}_{task}"
        tables[stem] = wide_table(select(df, "loso", pop, task))
        write_table(tables[stem], out, stem, f"Leave one scene out: {task} on {pop} encounters", _NOTES)
    others = select(df, "loso", ("same", "crossing", "standing"), "side")
    tables["loso_directions_side"] = wide_table(others[others["test_scene"] == POOLED], "population")
    write_table(tables["loso_directions_side"], out, "loso_directions_side", "Leave one scene out, pooled: the side "
                "of the other encounters (the head-on models applied to same-direction, crossing and standing ones; "
                "per scene in results.csv)", _NOTES)


def _write_sim_tables(df: pd.DataFrame, out: Path, tables: dict) -> None:
    for exp in ("sim_to_real", "sim_to_sim", "real_to_sim"):
        for task in TASKS:
            for pop in MAIN_POPULATIONS if task == "side_timing" else ("opposite",):
                d = select(df, exp, pop, task)
                per_scene = pd.concat([wide_table(g).assign(seed=sd) for sd, g in d.groupby("seed")])
                stem = f"{exp}_{pop}_{task}"
                write_table(per_scene, out, stem, f"{exp}: {task} on {pop} encounters, per generator seed", _NOTES)
                tables[stem] = wide_table(d[d["test_scene"].isin([POOLED, SYNTHETIC])], "seed")


def _write_tables(df: pd.DataFrame, stats: pd.DataFrame, out: Path) -> dict[str, pd.DataFrame]:
    """Every summary table (CSV + md); returns the README's versions by stem."""
    tables: dict[str, pd.DataFrame] = {}
    _write_loso_tables(df, out, tables)
    _write_sim_tables(df, out, tables)
    write_table(stats, out, "real_vs_generator", "Real opposite-direction encounters vs the generator's, measured "
                "alike", ["p10 / median / p90 over the encounters; lead: finite leads only (timing not none)"],
                floatfmt=".3g")
    return tables


def _pick(df: pd.DataFrame, experiment: str, population: str, task: str, method: str, scene: str = POOLED,
          seed: int = -1) -> pd.Series:
    d = select(df, experiment, population, task)
    d = d[(d["method"] == method) & (d["test_scene"] == scene) & (d["seed"] == seed)]
    return d.iloc[0] if len(d) else pd.Series({"accuracy": np.nan, "ci_low": np.nan, "ci_high": np.nan, "n": 0,
                                                "ties": 0})


def _over_seeds(df: pd.DataFrame, experiment: str, task: str, method: str, scene: str,
                population: str = "opposite") -> str:
    d = select(df, experiment, population, task)
    d = d[(d["method"] == method) & (d["test_scene"] == scene)]
    if d.empty:
        return "-"
    return f"{d['accuracy'].mean():.1f} % (seeds: {', '.join(f'{a:.1f}' for a in d['accuracy'])})"


def headline_table(df: pd.DataFrame) -> pd.DataFrame:
    """Pooled leave-one-scene-out figures: side, side x timing (8 classes) and side x timing of the stepped (6)."""
    cols = {"side": ("opposite", "side"), "side x timing": ("opposite", "side_timing"),
            "side x timing, stepped only": ("opposite_stepped", "side_timing")}
    parts = []
    for name, (pop, task) in cols.items():
        d = select(df, "loso", pop, task)
        d = d[d["test_scene"] == POOLED]
        parts.append(d.assign(cell=d.apply(_fmt, axis=1)).set_index("method")["cell"].rename(
            f"{name} (n={d['n'].iloc[0] if len(d) else 0})"))
    return pd.concat(parts, axis=1).fillna("").reset_index()


def _side_lines(df: pd.DataFrame, presets: Sequence[str]) -> list[str]:
    """The side target, per preset: at least 95 % and ahead of the majority and of both rule settings."""
    base = {m: _pick(df, "loso", "opposite", "side", m) for m in ("majority", *RULES)}
    lines = []
    for p in presets:
        h = _pick(df, "loso", "opposite", "side", f"hmm_{p}")
        a = _pick(df, "loso", "opposite", "side", f"hmm_{p}_approach")
        per_scene = select(df, "loso", "opposite", "side")
        per_scene = per_scene[(per_scene["method"] == f"hmm_{p}") & (per_scene["test_scene"] != POOLED)]
        ahead = all(h["accuracy"] > base[r]["accuracy"] for r in base)
        lines.append(f"- **Side, preset `{p}`: {_fmt(h)} %** pooled over the held-out scenes (per scene "
                     f"{', '.join(f'{v:.1f}' for v in per_scene['accuracy'])} %; {int(h['ties'])} ties). Target "
                     f"at least 95 %: **{'met' if h['accuracy'] >= 95 else 'not met'}**; ahead of the majority "
                     f"({_fmt(base['majority'])} %) and of both rule settings ({_fmt(base[RULES[1]])} % over the "
                     f"whole approach at quantisation 0, {_fmt(base[RULES[0]])} % on the HMMs' own chain): "
                     f"**{'yes' if ahead else 'no'}**. From the approach alone (`hmm_{p}_approach`, the prediction): "
                     f"{_fmt(a)} % ({int(a['ties'])} ties), {_versus(a, base[RULES[0]])} the rule on the same states "
                     f"and {_versus(a, base[RULES[1]])} the whole-approach rule.")
    return lines


def _versus(a: pd.Series, b: pd.Series) -> str:
    """How accuracy ``a`` stands to ``b``, by their 95 % intervals."""
    diff = f"{a['accuracy'] - b['accuracy']:+.1f} points"
    if a["ci_low"] > b["ci_high"]:
        return f"clearly ahead of ({diff}, intervals apart)"
    if a["ci_high"] < b["ci_low"]:
        return f"clearly behind ({diff}, intervals apart)"
    return f"level with ({diff}, intervals overlapping)"


def _timing_lines(df: pd.DataFrame, presets: Sequence[str]) -> list[str]:
    """Side x timing against its majority, over all opposite encounters and over the stepped ones."""
    lines = []
    for pop, what in (("opposite", "8 classes, timing `none` included"), ("opposite_stepped", "6 classes, "
                                                                            "only the encounters with a side step")):
        maj = _pick(df, "loso", pop, "side_timing", "majority")
        chance = _pick(df, "loso", pop, "side_timing", "chance")
        hs = [(p, _pick(df, "loso", pop, "side_timing", f"hmm_{p}")) for p in presets]
        lines.append(f"- Side x timing ({what}): " + "; ".join(
            f"`{p}` **{_fmt(h)} %**, {_versus(h, maj)} the majority" for p, h in hs)
            + f"; majority {_fmt(maj)} %, chance {_fmt(chance)} %.")
    return lines


def _sim_lines(df: pd.DataFrame, presets: Sequence[str]) -> list[str]:
    lines = []
    for p in presets:
        m = f"hmm_{p}"
        lines.append(f"- `{p}`, side: sim-to-real {_over_seeds(df, 'sim_to_real', 'side', m, POOLED)} vs "
                     f"real-to-real (loso) {_fmt(_pick(df, 'loso', 'opposite', 'side', m))} %; sim-to-sim "
                     f"{_over_seeds(df, 'sim_to_sim', 'side', m, SYNTHETIC)}; real-to-sim "
                     f"{_over_seeds(df, 'real_to_sim', 'side', m, SYNTHETIC)}.")
        lines.append(f"  Side x timing of the stepped encounters (6 classes): sim-to-real "
                     f"{_over_seeds(df, 'sim_to_real', 'side_timing', m, POOLED, 'opposite_stepped')} vs loso "
                     f"{_fmt(_pick(df, 'loso', 'opposite_stepped', 'side_timing', m))} %; sim-to-sim "
                     f"{_over_seeds(df, 'sim_to_sim', 'side_timing', m, SYNTHETIC, 'opposite_stepped')}; "
                     f"real-to-sim {_over_seeds(df, 'real_to_sim', 'side_timing', m, SYNTHETIC, 'opposite_stepped')}.")
    return lines


def _stats_lines(stats: pd.DataFrame) -> list[str]:
    r = stats[stats["encounters"] == "real, pooled"].iloc[0]
    g = stats[stats["encounters"] == "generator (human-human)"].iloc[0]

    def both(col: str, unit: str) -> str:
        return (f"real {r[col + '_median']:.2f} ({r[col + '_p10']:.2f} to {r[col + '_p90']:.2f}) {unit}, generator "
                f"{g[col + '_median']:.2f} ({g[col + '_p10']:.2f} to {g[col + '_p90']:.2f}) {unit}")

    return [f"- speed at the closest point, median (p10 to p90): {both('speed_m_s', 'm/s')};",
            f"- closest distance: {both('min_distance_m', 'm')};",
            "- lateral offset before any avoidance, the predicted miss distance 5 s before the closest point (signed: "
            f"+ on the passing side): {both('initial_miss_m', 'm')};",
            f"- course correction (closest distance minus that initial miss): {both('correction_m', 'm')};",
            f"- lead of the side step, where there is one: {both('lead_s', 's')};",
            f"- no side step in the window (timing `none`): real {r['no_step_pct']:.1f} %, generator "
            f"{g['no_step_pct']:.1f} %; early / mid / late: real {r['early_pct']:.0f} / {r['mid_pct']:.0f} / "
            f"{r['late_pct']:.0f} %, generator {g['early_pct']:.0f} / {g['mid_pct']:.0f} / {g['late_pct']:.0f} %.",
            "", "For a harder generator (item 5): its pairs all start on a collision course (initial miss "
            f"{g['initial_miss_m_median']:.2f} m) and both step aside by a fixed-shape move; real pairs mostly start "
            f"already offset (median {r['initial_miss_m_median']:.2f} m) and correct their course by "
            f"{r['correction_m_median']:.2f} m (median; {r['closer_pct']:.0f} % end up closer than they were "
            f"heading, against {g['closer_pct']:.0f} % on the generator), {r['no_step_pct']:.0f} % show no side step "
            f"in the window, speeds spread from {r['speed_m_s_p10']:.2f} to {r['speed_m_s_p90']:.2f} m/s (p10 to "
            f"p90), and the leads of those who do step spread over {r['lead_s_p10']:.1f} to {r['lead_s_p90']:.1f} s "
            "(capped by the 5 s window)."]


def _explanations(df: pd.DataFrame, presets: Sequence[str], seed: int) -> list[str]:
    """What the figures mean (mechanisms fixed by the definitions; the numbers from ``df``)."""
    rule_q0 = _pick(df, "loso", "opposite", "side", RULES[1])
    synth_rule = _pick(df, "real_to_sim", "opposite", "side", RULES[1], SYNTHETIC, seed)
    lines = [
        "- **What the whole-window figure measures.** The side label is the sign of `(v_l - v_k) x (p_l - p_k)` at "
        "the closest point, and the window's chain runs through that point, where QTC_C's side symbols c and d carry "
        "that sign (`-` for left, `+` for right; both, for a head-on pass). A model that reads the chain after the "
        "closest point is shown the answer; the whole-window accuracy says the pipeline keeps that evidence, not "
        "that the side is predicted. The prediction is `hmm_<preset>_approach` (the states up to the closest point, "
        "as the rule votes), to be compared with `sign_vote_window_q0.01`, the rule on the same states.",
        f"- **Which rule is the issue's ~93 %.** `sign_vote_approach_q0` ({_fmt(rule_q0)} % on {int(rule_q0['n'])} "
        "encounters): every state while both people are in the scene up to the closest point, quantisation 0, "
        "collapsed. On the HMMs' chain (10 Hz, 0.01 m, the 5 s window) the same vote gets "
        f"{_fmt(_pick(df, 'loso', 'opposite', 'side', RULES[0]))} %; both are rows, neither was chosen for the "
        "model's sake.",
        "- **Timing `none`.** Most real pairs never come onto a collision course within the 5 s window (the "
        "predicted miss distance stays above 20 % of the closest distance; below), so side x timing has a fourth "
        "timing per side that the generator lacks; among the encounters with a side step "
        "the timing is barely told apart (see the stepped row), as on the generator itself (`experiments/passby`: "
        "26 % six-class on clean human-human chains; sim-to-sim here).",
    ]
    if "strands" in presets:
        r = _pick(df, "sim_to_real", "opposite", "side", "hmm_strands", POOLED, seed)
        lines.append(f"- **The STRANDS preset** has no emission floor (`pseudo_emission` 0): a QTC state that no "
                     "training chain showed scores minus infinity in every model, the models tie and the tie goes to "
                     f"the first label. Trained on the generator and tested on real chains, {int(r['ties'])} of "
                     f"{int(r['n'])} side decisions tie (seed {seed}) and the accuracy is {_fmt(r)} %; trained on the "
                     "other real scenes it ties less (the ties column above). The `seed` preset's pseudo-emissions "
                     "keep every likelihood finite.")
    lines.append(f"- The whole-approach rule gets {_fmt(synth_rule)} % on the generator's test split (seed {seed}): at "
                 "quantisation 0 the side symbols flicker along the generator's long straight approach (8-11 m) and "
                 "a collapsed chain votes once per state, however short.")
    return lines


def write_readme(out: Path, df: pd.DataFrame, tables: dict, stats: pd.DataFrame, counts: pd.DataFrame,
                 cmd: str, presets: Sequence[str], seed: int, elapsed_s: float) -> None:
    """``README.md``: the command, the machine, the encounters, the tables and the reading (``seed``: the
    generator seed of the confusions and the single-seed figures)."""
    parts = [
        "# Seed 003's pass-by HMMs on real people (ETH / UCY; issue 18 item 4)", "",
        "Regenerate everything here (tables, confusions, figures, this README, its reading included):", "",
        "```bash", cmd, "```", "",
        f"Machine: {cpu_model()}, {os.cpu_count()} cores, a busy VM shared with other jobs; the whole run took "
        f"{elapsed_s / 60:.0f} min on one thread. Data: `--data`, default `{DEFAULT_DATA}` (the four ETH / UCY test "
        "files, `shared/data/pedestrians/README.md`). Method and definitions: the docstring of "
        "`src/hriml/bench/passby_real.py`. Nothing is tuned: the chain settings (10 Hz, quantisation 0.01 m, the "
        "5 s window), the presets and the side rule (`max_model`) are `experiments/passby`'s, the encounter rule "
        "is `hriml.data.encounters`' default; all were fixed before a test scene was scored. The HMMs are trained "
        "on the opposite-direction encounters of the training scenes, one model per side x timing class present "
        "(8). Leave-one-scene-out is deterministic (Baum-Welch starts from the preset's matrices); `--seeds` are "
        "the generator's seeds for the synthetic parts.", "",
        "## Encounters (10 Hz, closest distance within 2 m, 1 m approach and separation within 5 s)", "",
        _md(counts), "",
        "The main tables use the opposite-direction encounters (as the issue counts them); same-direction, crossing "
        "and standing ones are left out of training and scored in a second table.", "",
        "## Held-out scenes, pooled (`loso_*.md`, `figures/accuracy.png`)", "", _md(headline_table(df)), "",
        "## Reading", "", *_side_lines(df, presets), *_timing_lines(df, presets), "",
        *_explanations(df, presets, seed), "",
        "### Sim-to-real and the reverse (mean over the generator seeds)", "", *_sim_lines(df, presets), "",
        "### Real people vs the generator (`real_vs_generator.md`, `figures/real_vs_generator.png`)", "",
        "Opposite-direction encounters, both measured by the same extraction (the generator's human-human pass-bys "
        "sampled at 2.5 Hz like the annotations, then resampled to 10 Hz):", "", *_stats_lines(stats), "",
        "## Per held-out scene: side (`loso_opposite_side.md`)", "", _md(tables["loso_opposite_side"]), "",
        "## Per held-out scene: side x timing (`loso_opposite_side_timing.md`)", "",
        _md(tables["loso_opposite_side_timing"]), "",
        "Only the encounters with a side step (6 classes, `loso_opposite_stepped_side_timing.md`):", "",
        _md(tables["loso_opposite_stepped_side_timing"]), "",
        "## The head-on models on the other encounters, pooled (`loso_directions_side.md`)", "",
        _md(tables["loso_directions_side"]), "",
        "## Generator seeds: sim-to-real (pooled over the real scenes), sim-to-sim, real-to-sim", "",
        "Side, sim-to-real (`sim_to_real_opposite_side.md` per scene):", "", _md(tables["sim_to_real_opposite_side"]),
        "", "Side x timing of the stepped encounters, sim-to-real:", "",
        _md(tables["sim_to_real_opposite_stepped_side_timing"]), "",
        "Side, sim-to-sim (the generator's held-out human-human split):", "",
        _md(tables["sim_to_sim_opposite_side"]), "",
        "Side, real-to-sim (trained on all four real scenes, tested on that split):", "",
        _md(tables["real_to_sim_opposite_side"]), "",
        "## Files", "",
        "- `results.csv`: every count (experiment, train, test scene, population, task, method, preset, seed, n, "
        "correct, ties, accuracy, interval); `loso_*`, `sim_to_*`, `real_to_sim_*`: the tables (CSV + md);",
        "- `confusion_<experiment>_hmm_<preset>_<task>.csv` / `.md` (loso pooled; sim-to-real and real-to-sim: seed "
        f"{seed}); `figures/accuracy.png`, `figures/confusion_loso.png`, `figures/real_vs_generator.png`;",
        "- `real_vs_generator.csv` / `.md`: the measures per scene, pooled and on the generator.", ""]
    atomic_write_text(out / "README.md", "\n".join(parts))


def encounter_counts(scenes: list[Scene]) -> pd.DataFrame:
    """Encounters per scene and direction, and the opposite ones' side and timing shares."""
    rows = []
    for sc in scenes:
        opp = [e for e in sc.encounters if e.direction == "opposite"]
        c = Counter(e.direction for e in sc.encounters)
        rows.append({"scene": sc.name, **{d: c[d] for d in ("opposite", "same", "crossing", "standing")},
                     "opposite right %": 100.0 * sum(e.side == "right" for e in opp) / max(len(opp), 1),
                     "opposite timing none %": 100.0 * sum(e.timing == "none" for e in opp) / max(len(opp), 1)})
    df = pd.DataFrame(rows)
    tot = df[["opposite", "same", "crossing", "standing"]].sum()
    allopp = [e for sc in scenes for e in sc.encounters if e.direction == "opposite"]
    df.loc[len(df)] = {"scene": "all", **tot.to_dict(),
                       "opposite right %": 100.0 * sum(e.side == "right" for e in allopp) / max(len(allopp), 1),
                       "opposite timing none %": 100.0 * sum(e.timing == "none" for e in allopp) / max(len(allopp), 1)}
    return df.round(1)


# ---------------------------------------------------------------------------------------------------------
# Command line
# ---------------------------------------------------------------------------------------------------------


def _args(argv: Sequence[str] | None) -> argparse.Namespace:
    ap = argparse.ArgumentParser(prog="hriml-bench passby-real", description=__doc__.split("\n")[0])
    ap.add_argument("--data", default=DEFAULT_DATA, help=f"folder of ETH / UCY files (default {DEFAULT_DATA})")
    ap.add_argument("--scenes", nargs="+", default=None,
                    help="file stems to use (default: every *.txt of --data but LICENSE*)")
    ap.add_argument("--out", default="experiments/passby_real")
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2],
                    help="generator seeds of the sim-to-real / real-to-sim runs (leave-one-scene-out is deterministic)")
    ap.add_argument("--presets", nargs="+", default=list(PRESET_NAMES), choices=list(PRESETS))
    ap.add_argument("--source", default="annotated", choices=list(SOURCES), help="where the chains come from")
    ap.add_argument("--n-sim-train", type=int, default=175, help="generator pass-bys per class for training")
    ap.add_argument("--n-sim-test", type=int, default=25, help="generator test pass-bys per class")
    ap.add_argument("--n-stats", type=int, default=50, help="generator pass-bys per class for real_vs_generator")
    a = ap.parse_args(argv)
    for name in ("n_sim_train", "n_sim_test", "n_stats"):
        if getattr(a, name) < 1:
            ap.error(f"--{name.replace('_', '-')} must be >= 1, got {getattr(a, name)}")
    return a


def _command(a: argparse.Namespace) -> str:
    seeds = " ".join(map(str, a.seeds))
    cmd = f"OMP_NUM_THREADS=1 hriml-bench passby-real --data {a.data} --out {a.out} --seeds {seeds}"
    if a.scenes:
        cmd += f" --scenes {' '.join(a.scenes)}"
    if list(a.presets) != list(PRESET_NAMES):
        cmd += f" --presets {' '.join(a.presets)}"
    defaults = {"source": "annotated", "n_sim_train": 175, "n_sim_test": 25, "n_stats": 50}
    for k, v in defaults.items():
        if getattr(a, k) != v:
            cmd += f" --{k.replace('_', '-')} {getattr(a, k)}"
    return cmd


def main(argv: Sequence[str] | None = None) -> int:
    """``hriml-bench passby-real``: every experiment into ``--out`` (tables, confusions, figures, README)."""
    a = _args(argv)
    if not logging.getLogger().handlers:
        logging.basicConfig(level=logging.INFO, format="[%(asctime)s][%(name)s] %(message)s")
    t0 = time.perf_counter()
    out = Path(a.out)
    (out / "figures").mkdir(parents=True, exist_ok=True)
    scenes = load_scenes(Path(a.data), a.scenes)
    samples = real_samples(scenes, a.source)
    folds = run_loso(samples, a.presets)
    folds += run_sim(samples, a.presets, a.seeds, a.n_sim_train, a.n_sim_test)
    folds += run_real_to_sim(samples, a.presets, a.seeds, a.n_sim_test)
    df = results_table(folds)
    atomic_write_text(out / "results.csv", df.to_csv(index=False))
    stats, raw = real_vs_generator(scenes, a.seeds[0], a.n_stats)
    tables = _write_tables(df, stats, out)
    confusions = write_confusions(folds, out, a.presets, a.seeds[0])
    plot_accuracy(df, out / "figures" / "accuracy.png")
    plot_confusions(confusions, a.presets, out / "figures" / "confusion_loso.png")
    plot_real_vs_generator(raw, out / "figures" / "real_vs_generator.png")
    write_readme(out, df, tables, stats, encounter_counts(scenes), _command(a), a.presets, a.seeds[0],
                 time.perf_counter() - t0)
    log.info("passby-real: wrote %s in %.0f s", out, time.perf_counter() - t0)
    return 0
