"""``hriml-replay scenario=passby_online``: a pass-by classified online from the people tracker's output.

A robot drives straight down a corridor and a person circumvents it on the left or right, starting early,
mid or late (seed 003 §III; :func:`hriml.data.pedestrians.make_passby`, ``kind="robot_human"``). Frame by
frame (``qtc.rate_hz``), the simulated detectors' messages up to that time go into the people tracker, the
followed person's position and the robot's give the next QTC_C state(s) (:class:`hriml.qsr.qtc.OnlineQTC`:
the same chain as the offline one), and the forward recursion of each HMM advances by those states
(:class:`hriml.qsr.hmm.OnlineForward`). The decided side at a frame is the side of the model with the
highest prefix log-likelihood (``decide_side_by: max_model``; ``sum``: the larger log-sum-exp over each side's models).

A side counts as decided only when it leads the other by ``decision_margin`` nats of log-likelihood
(default 2.3, a likelihood ratio of 10). Reported per encounter: the side at the end, the *decision time* (the
first frame from which the decided side is correct at every later frame up to the closest approach) and its *lead*
before the closest approach and
its delay after the person's circumvention onset; per frame, the time of tracking, QTC and HMM.

The classifier is a ``qtc_hmm.npz`` of ``hriml-train task=qtc_hmm`` or its ``.onnx`` export; its run's
``config.yaml`` (beside it or one folder up) supplies the QTC settings, the tracker and the detectors so that
the chains are made as in training; without one the scenario's are used. ``classifier: null`` trains a small
classifier first (``train_per_class`` human-human chains per model).
"""

from __future__ import annotations

import logging
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pandas as pd
from hydra.core.hydra_config import HydraConfig
from omegaconf import OmegaConf

from hriml.data.passby_scene import corridor_clutter
from hriml.data.pedestrians import PASSBY_SIDES, PASSBY_TIMINGS, make_passby
from hriml.data.rosbag import detector_topics
from hriml.files import atomic_write_text
from hriml.perception.passby_tracking import (
    Encounter,
    PersonFollower,
    default_tracker_config,
    feed,
    make_detectors,
    simulated_encounter,
)
from hriml.qsr.qtc import OnlineQTC
from hriml.qsr.states import state_index
from hriml.sim.record import passby_messages, write_mcap
from hriml.sim.recorded import read_passby_recording
from hriml.tables import new_figure, save_figure
from hriml.training.tracking import log_replay_run

log = logging.getLogger("hriml.replay")

SCENARIO_KEYS = {"kind", "name", "classifier", "n_per_class", "seed", "qtc", "tracker", "detectors",
                 "decide_side_by", "decision_margin", "corridor_clutter", "train_per_class", "preset",
                 "mocap_jitter_m"}


def _run_config(classifier: Path) -> dict | None:
    for folder in (classifier.parent, classifier.parent.parent):
        f = folder / "config.yaml"
        if f.is_file():
            cfg = OmegaConf.to_container(OmegaConf.load(f), resolve=False)
            if isinstance(cfg, dict) and isinstance(cfg.get("qtc_hmm"), dict):
                return cfg["qtc_hmm"]
    return None


class _OnnxForward:
    """Online scoring through the exported graph: the whole chain so far, every frame (the deployed path)."""

    def __init__(self, path: Path):
        from hriml.qsr.hmm_onnx import OnnxQTCClassifier  # onnxruntime and scipy: only an .onnx classifier needs them

        self.clf = OnnxQTCClassifier(path)
        self.labels = list(self.clf.labels)
        self.reset()

    def reset(self):
        self.chain: list[int] = []

    @property
    def n(self) -> int:
        return len(self.chain)

    def push(self, states):
        s = np.asarray(states)
        if s.size:
            self.chain.extend(int(i) for i in state_index(s))

    def prefix_log_likelihoods(self):
        if not self.chain:
            return np.zeros(len(self.labels))
        return self.clf.log_likelihoods([np.array(self.chain)])[0]  # with the end symbol: the chain if it ended now


def _classifier(scn: dict, out: Path):
    """(online scorer factory, labels, settings source) from ``scenario.classifier``."""
    from hriml.qsr.hmm import OnlineForward, QTCClassifier  # scipy: only this scenario, not hriml-replay --help

    path = scn.get("classifier")
    if path is None:
        from hriml.training.qtc_hmm_task import run_passby_experiment  # scipy.stats: keeps hriml-replay --help fast

        n = int(scn.get("train_per_class", 60))
        log.info("passby_online: no classifier given: training six HMMs on %d human-human chains each", n)
        run_passby_experiment({"preset": scn.get("preset", "seed"), "n_train_per_class": n, "n_test_per_class": 1,
                               "qtc": scn.get("qtc"), "tracker": scn.get("tracker"), "detectors": scn.get("detectors"),
                               "corridor_clutter": scn.get("corridor_clutter", True),
                               "mocap_jitter_m": scn.get("mocap_jitter_m", 0.01)}, int(scn.get("seed", 0)),
                              out / "classifier")
        path = out / "classifier" / "qtc_hmm.npz"
    path = Path(str(path)).expanduser()
    if not path.is_file():
        raise FileNotFoundError(f"scenario.classifier={path}: not found (a qtc_hmm.npz of hriml-train task=qtc_hmm, "
                                "or its .onnx from hriml-export)")
    if path.suffix == ".onnx":
        scorer = _OnnxForward(path)
        return (lambda: scorer), scorer.labels, path
    if path.suffix != ".npz":
        raise ValueError(f"scenario.classifier={path}: expected a .npz (hriml-train task=qtc_hmm) or .onnx file")
    clf = QTCClassifier.load(path)
    return (lambda: OnlineForward(clf)), clf.labels, path


def _decide(ll: np.ndarray, labels: list[str], how: str, margin: float) -> str:
    """The side whose score (:func:`hriml.training.qtc_hmm_task.side_scores`) beats the other side's by at least
    ``margin`` nats (a likelihood ratio of ``exp(margin)``), else ``"undecided"``: before the person moves
    aside both sides explain the chain equally well, and a tie is no decision."""
    from hriml.training.qtc_hmm_task import SIDES, side_scores  # scipy.stats: keeps hriml-replay --help fast

    left, right = side_scores(ll[None], labels, how)[0]
    if abs(left - right) < margin or not np.isfinite(left - right):
        return "undecided"
    return SIDES[0] if left > right else SIDES[1]


def run_encounter(enc: Encounter, scorer, labels, settings, tracker_cfg, how: str, margin: float,
                  keep_tracks: bool = False) -> tuple[dict, list]:
    """One encounter online; returns its record and the per-frame rows (time, decided side, stage times; with
    ``keep_tracks`` also the tracker's ``tracks`` arrays and the followed ``person``, for :mod:`hriml.sim.record`)."""
    from hriml.perception.people_tracker import PeopleTracker  # scipy.stats: keeps hriml-replay --help fast

    tracker = PeopleTracker(tracker_cfg)
    qtc = OnlineQTC(settings.quantisation_threshold, validate=settings.validate, collapse=settings.collapse)
    scorer.reset()
    frames, follower, j = [], PersonFollower(), 0
    for i, tg in enumerate(enc.grid):
        t0 = time.perf_counter()
        j = feed(tracker, enc.msgs, j, tg)
        person = follower.step(tracker, enc.pose[i])
        t1 = time.perf_counter()
        states = qtc.push(person, enc.pose[i, :2]) if person is not None else np.zeros((0, 4), dtype=np.int8)
        t2 = time.perf_counter()
        scorer.push(states)
        side = _decide(scorer.prefix_log_likelihoods(), labels, how, margin) if scorer.n else "undecided"
        t3 = time.perf_counter()
        frames.append({"t": float(tg), "side": side, "tracked": person is not None, "new_states": len(states),
                       "tracking_ms": 1e3 * (t1 - t0), "qtc_ms": 1e3 * (t2 - t1), "hmm_ms": 1e3 * (t3 - t2),
                       "frame_ms": 1e3 * (t3 - t0)})
        if keep_tracks:
            frames[-1].update(tracks=tracker.arrays(), person=person)
    return _score(enc, frames), frames


def _score(enc: Encounter, frames: list) -> dict:
    """The encounter's record: the side at the end and the decision time (module docstring)."""
    truth = enc.labels["side"]
    sides = np.array([f["side"] for f in frames])
    ts = enc.grid
    before = ts <= enc.t_closest
    ok = sides == truth
    # decision: the first frame from which every frame up to the closest approach is correct
    decided = None
    if before.any() and ok[before][-1]:
        wrong = np.flatnonzero(~ok[before])
        first = 0 if len(wrong) == 0 else int(wrong[-1]) + 1
        decided = float(ts[before][first])
    return {"class": enc.labels["class"], "side": truth, "timing": enc.labels["timing"], "final_side": sides[-1],
            "final_correct": bool(sides[-1] == truth), "correct_at_closest": bool(before.any() and ok[before][-1]),
            "decided_before_onset": bool(decided is not None and decided < enc.onset),
            "decision_t": decided,
            "lead_before_closest_s": (enc.t_closest - decided) if decided is not None else np.nan,
            "after_onset_s": (decided - enc.onset) if decided is not None else np.nan,
            "t_closest": enc.t_closest, "onset": enc.onset, "frames": len(frames),
            "tracked_share": float(np.mean([f["tracked"] for f in frames]))}


def _simulated_runs(scn: dict, detectors, settings, seed: int) -> Iterator[tuple[Encounter, int]]:
    """``n_per_class`` simulated encounters per (side, timing), with their repetition index."""
    clutter = corridor_clutter(seed) if scn.get("corridor_clutter", True) else np.zeros((0, 2))
    rng = np.random.default_rng([seed, 3])  # not the training stream
    for side in PASSBY_SIDES:
        for timing in PASSBY_TIMINGS:
            for r in range(int(scn.get("n_per_class", 10))):
                pb = make_passby(side, timing, rng, kind="robot_human")
                yield simulated_encounter(pb, detectors, clutter, int(rng.integers(2**31)), settings.rate_hz), r


def passby_replay(cfg, record: Path | None = None, recording: Path | None = None) -> dict:
    """The ``passby_online`` scenario of ``hriml-replay`` (see the module docstring); ``record``: an MCAP file to
    write the encounters to (:func:`hriml.sim.record.passby_messages`); ``recording``: such a file (or a bag with
    its topics) whose encounters are run instead of simulated ones
    (:func:`hriml.sim.recorded.read_passby_recording`)."""
    from hriml.perception.people_tracker import load_tracker_config  # scipy.stats: keeps hriml-replay --help fast
    from hriml.training.qtc_hmm_task import QTCSettings, side_of  # scipy.stats (see above)

    scn = OmegaConf.to_container(cfg.scenario, resolve=True)
    unknown = sorted(set(scn) - SCENARIO_KEYS)
    if unknown:
        raise ValueError(f"scenario (passby_online): unknown keys {unknown}; expected some of {sorted(SCENARIO_KEYS)}")
    how = scn.get("decide_side_by", "max_model")
    margin = float(scn.get("decision_margin", 2.3))
    if not margin >= 0:
        raise ValueError(f"scenario.decision_margin must be >= 0 (nats), got {margin!r}")
    n = int(scn.get("n_per_class", 10))
    if n < 1:
        raise ValueError(f"scenario.n_per_class must be >= 1, got {n}")
    out = Path(cfg.out_dir) if cfg.get("out_dir") else Path(HydraConfig.get().runtime.output_dir)
    (out / "figures").mkdir(parents=True, exist_ok=True)
    atomic_write_text(out / "config.yaml", OmegaConf.to_yaml(cfg, resolve=True))
    make_scorer, labels, source = _classifier(scn, out)
    side_of(np.zeros((1, len(labels))), list(labels), how)  # a bad decide_side_by fails before the work
    run_cfg = _run_config(Path(source)) or {}
    settings = QTCSettings.from_dict(run_cfg.get("qtc") or scn.get("qtc"))
    tracker_raw = run_cfg.get("tracker") or scn.get("tracker") or default_tracker_config()
    tracker_cfg = load_tracker_config(tracker_raw)
    detectors = make_detectors(run_cfg.get("detectors") or scn.get("detectors")
                               or ["leg_detector", "upper_body_detector"])
    if recording is not None:
        runs = read_passby_recording(recording, detector_topics(tracker_raw))
        log.info("passby_online: %d recorded encounters from %s", len(runs), recording)
    else:
        runs = _simulated_runs(scn, detectors, settings, int(scn.get("seed", 0)))
    scorer = make_scorer()
    records, frames, kept = [], [], []
    t_start = time.perf_counter()
    for enc, r in runs:
        rec, fr = run_encounter(enc, scorer, list(labels), settings, tracker_cfg, how, margin,
                                keep_tracks=record is not None)
        records.append({**rec, "repetition": r})
        if record is not None:
            kept.append((enc, fr, r))
        frames += [{**_without_tracks(f), "class": rec["class"], "repetition": r} for f in fr]
        if len(records) % max(n, 1) == 0:
            log.info("passby_online: %d encounters (%.0f s)", len(records), time.perf_counter() - t_start)
    if record is not None:  # the encounters as ROS 2 messages, on the seed's tracker topics (Foxglove)
        write_mcap(record, passby_messages(kept, detector_topics(tracker_raw)))
        log.info("recorded %d encounters in %s", len(kept), record)
    rec_df, fr_df = pd.DataFrame(records), pd.DataFrame(frames)
    rec_df.to_csv(out / "records.csv", index=False)
    table = _summary(rec_df)
    timing = _timing(fr_df)
    table.to_csv(out / "results.csv", index=False)
    timing.to_csv(out / "timing.csv", index=False)
    per_class = rec_df.groupby("class").size()
    lo, hi = int(per_class.min()), int(per_class.max())
    n_text = f"{n}" if recording is None else f"{lo if lo == hi else f'{lo}-{hi}'} recorded ({recording.name})"
    atomic_write_text(out / "results.md", _markdown(table, timing, source, settings, how, margin, n_text))
    _figure(rec_df, fr_df, out / "figures" / "decision_lead.png")
    summary = {"scenario": "passby_online", "encounters": len(rec_df), "classifier": str(source),
               **{k: float(v) for k, v in table[table["timing"] == "all"].iloc[0].items() if k != "timing"},
               "frame_ms_mean": float(fr_df["frame_ms"].mean()),
               "frame_ms_p95": float(fr_df["frame_ms"].quantile(0.95)), "out_dir": str(out)}
    if cfg.get("mlflow"):
        summary["mlflow_run_id"] = _log_mlflow(scn, summary, out)
    log.info("passby_online: %s", (out / "results.md").read_text())
    return summary


def _without_tracks(frame: dict) -> dict:
    return {k: v for k, v in frame.items() if k not in ("tracks", "person")}


def _summary(df: pd.DataFrame) -> pd.DataFrame:
    rows = []
    for timing, g in [("all", df), *df.groupby("timing", sort=False)]:
        rows.append({"timing": timing, "encounters": len(g), "final_correct_pct": 100 * g["final_correct"].mean(),
                     "decided_before_closest_pct": 100 * g["correct_at_closest"].mean(),
                     "lead_median_s": g["lead_before_closest_s"].median(),
                     "lead_p25_s": g["lead_before_closest_s"].quantile(0.25),
                     "after_onset_median_s": g["after_onset_s"].median(),
                     "decided_before_onset_pct": 100 * g["decided_before_onset"].mean(),
                     "tracked_share_pct": 100 * g["tracked_share"].mean()})
    return pd.DataFrame(rows)


def _timing(fr: pd.DataFrame) -> pd.DataFrame:
    rows = []
    for stage in ("tracking_ms", "qtc_ms", "hmm_ms", "frame_ms"):
        v = fr[stage].to_numpy()
        rows.append({"stage": stage.removesuffix("_ms").replace("frame", "per frame (all)"), "mean_ms": v.mean(),
                     "p50_ms": np.median(v), "p95_ms": np.quantile(v, 0.95), "max_ms": v.max()})
    return pd.DataFrame(rows)


def _markdown(table, timing, source, settings, how, margin, n) -> str:
    return ("# Online pass-by classification (seed 003 §III): tracker -> QTC_C -> six HMMs, frame by frame\n\n"
            f"Classifier `{source}`; {n} robot-human encounters per (side, timing); QTC at {settings.rate_hz:g} Hz, "
            f"quantisation {settings.quantisation_threshold:g} m; side by `{how}` with a margin of {margin:g} nats "
            "(else undecided). *Decided*: the decided side is "
            "correct at every frame from the decision time to the closest approach; *lead*: closest approach minus "
            "decision time; *after onset*: decision time minus the person's circumvention onset.\n\n"
            + table.to_markdown(index=False, floatfmt=".2f")
            + "\n\n## Per-frame cost (this CPU, one thread)\n\n" + timing.to_markdown(index=False, floatfmt=".3f")
            + "\n")


def _figure(rec: pd.DataFrame, fr: pd.DataFrame, path: Path) -> None:
    fig = new_figure((11, 4))
    ax = fig.subplots(1, 2)
    for timing, g in rec.groupby("timing", sort=False):
        ax[0].hist(g["lead_before_closest_s"].dropna(), bins=np.arange(0, 8.25, 0.25), alpha=0.5, label=timing)
    ax[0].set(xlabel="decision lead before closest approach (s)", ylabel="encounters",
              title="When the correct side is decided")
    ax[0].legend(title="circumvention")
    fr = fr.copy()
    ax[1].hist([fr["tracking_ms"], fr["qtc_ms"], fr["hmm_ms"]], bins=40, label=["tracking", "QTC", "HMM"], log=True)
    ax[1].set(xlabel="ms per frame", ylabel="frames", title="Per-frame cost")
    ax[1].legend()
    fig.tight_layout()
    save_figure(fig, path, dpi=110)


def _log_mlflow(scn: dict, summary: dict, out: Path) -> str | None:
    """One run of experiment ``hriml-replay``: the scenario's parameters, the summary numbers, the folder."""
    params = {k: scn.get(k) for k in ("classifier", "n_per_class", "seed", "decide_side_by", "decision_margin")}
    return log_replay_run(f"passby_online_{out.name}", params, summary, out)
