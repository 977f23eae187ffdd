"""Seed 003 §II-B / §III on simulated office scenes: multi-object tracking scores of the people tracker.

The seed shows its multi-sensor tracker only qualitatively (Fig. 7: "the multisensor tracking compensates
for false negatives of the detectors") and defers the quantitative evaluation to [14]. This module measures
it on the synthetic stand-in of the seed's office deployment:

* scenes: ``hriml.data.pedestrians.make_office_scene`` (people walking between desks, kitchen, doors; sitting
  at desks; a patrolling robot), one per seed;
* detectors: ``hriml.sensing.people_detectors`` ``LegDetector`` (laser, 270 deg, 8 m, 12.5 Hz) and
  ``UpperBodyDetector`` (RGB-D, 58 deg, 5 m, ~22.5 Hz, blind to sitting people), their messages merged in
  time order; the same detections are reused by every detector set of a seed;
* detector sets: legs only, upper body only (both with the config file's matching algorithm), both with
  ``NN`` and both with ``NNJPDA`` (``matching_algorithm`` overridden for both detectors);
* tracker: :class:`hriml.perception.people_tracker.PeopleTracker` with ``conf/people_tracker/default.yaml``
  (loaded with ``OmegaConf.load`` from the installed package), unused detectors removed;
* scoring at ``score_hz`` (10 Hz): the tracker is fed every message stamped up to the scoring time, predicted
  to it, and its confirmed tracks are compared with ground truth by ``motmetrics`` (``MOTAccumulator``,
  Euclidean distance in the floor plane, gated at ``gate_m`` = 1.0 m). Ground truth = the people present in
  the robot's perception area (the laser's 270 deg x 8 m around the robot, occluded or not); people outside
  it are "don't care": a track matched to one of them (Hungarian on the gated distances) is dropped from the
  hypotheses instead of counting as a false positive, as MOT benchmarks treat ignore regions.

Reported per run: MOTA, MOTP (mean distance of matches, m), ID switches, IDF1, FP (``FP_clutter``: those
within 0.4 m of a fixed clutter spot), FN, ground-truth
objects, ``gt_entries`` (how often a person enters the scored area, the first time included: a tracker
without re-identification needs at least that many tracks, and each re-entry is likely an ID switch),
mostly tracked / lost, tracks created, and the tracker's updates/s (detector messages per second of
``add_detections`` CPU time) on this machine.

The table, the figure, the trajectories and the README of ``experiments/people_tracking``: ``hriml-bench
people-tracking`` (:mod:`hriml.bench.people_tracking`).
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd
from omegaconf import OmegaConf
from scipy.optimize import linear_sum_assignment

import hriml.conf
from hriml.data.pedestrians import OfficeScene, make_office_scene
from hriml.files import atomic_write_text
from hriml.perception.people_tracker import PeopleTracker, load_tracker_config, track_uuid
from hriml.perception.trajectory_stitching import TrajectoryStitcher, reassemble
from hriml.sensing.people_detectors import Detections, default_detectors, detect_scene, merge_streams

__all__ = [
    "DETECTOR_SETS",
    "RunResult",
    "default_config_path",
    "load_default_config",
    "tracker_config_for",
    "score_frame",
    "evaluate_run",
    "run_all",
    "summarise",
    "write_trajectories",
]

# name -> (detectors, matching_algorithm override or None = keep the config file's)
DETECTOR_SETS: dict[str, tuple[tuple[str, ...], str | None]] = {
    "legs": (("leg_detector",), None),
    "upper_body": (("upper_body_detector",), None),
    "both_NN": (("leg_detector", "upper_body_detector"), "NN"),
    "both_NNJPDA": (("leg_detector", "upper_body_detector"), "NNJPDA"),
}
ROI_RANGE_M = 8.0  # the leg detector's range: the robot's perception area
ROI_FOV_DEG = 270.0  # the laser's field of view
CLUTTER_RADIUS_M = 0.4  # a false positive this close to a clutter spot is counted in FP_clutter
METRICS = ["mota", "motp", "num_switches", "idf1", "num_false_positives", "num_misses", "num_unique_objects",
           "num_matches", "mostly_tracked", "mostly_lost", "num_frames"]


def default_config_path() -> Path:
    """``conf/people_tracker/default.yaml`` of the installed package."""
    return Path(hriml.conf.__file__).parent / "people_tracker" / "default.yaml"


def load_default_config() -> dict:
    """The packaged tracker config as a plain dict (``OmegaConf.load``), without the
    ``bayes_people_tracker:`` wrapper if it has one."""
    path = default_config_path()
    if not path.is_file():
        raise FileNotFoundError(f"tracker config not found: {path}")
    cfg = OmegaConf.to_container(OmegaConf.load(path), resolve=True)
    if isinstance(cfg, dict) and set(cfg) == {"bayes_people_tracker"}:
        cfg = cfg["bayes_people_tracker"]
    if not isinstance(cfg, dict) or "detectors" not in cfg:
        raise ValueError(f"{path}: expected a mapping with 'detectors'")
    return cfg


def tracker_config_for(detectors: Sequence[str], algorithm: str | None, base: dict | None = None):
    """A ``TrackerConfig`` of ``base`` (default: the packaged file) restricted to ``detectors``, with every
    detector's ``matching_algorithm`` set to ``algorithm`` (``None`` keeps the file's)."""
    base = load_default_config() if base is None else base
    missing = [d for d in detectors if d not in base["detectors"]]
    if missing:
        raise ValueError(f"detectors {missing} are not in the tracker config (has {sorted(base['detectors'])})")
    cfg = {k: v for k, v in base.items() if k != "detectors"}
    cfg["detectors"] = {}
    for d in detectors:
        det = dict(base["detectors"][d])
        if algorithm is not None:
            det.pop("association_algorithm", None)
            det["matching_algorithm"] = algorithm
        cfg["detectors"][d] = det
    return load_tracker_config(cfg)


def _in_roi(xy: np.ndarray, pose: np.ndarray, range_m: float = ROI_RANGE_M, fov_deg: float = ROI_FOV_DEG):
    rel = xy - pose[:2]
    d = np.linalg.norm(rel, axis=-1)
    b = np.degrees(np.angle(np.exp(1j * (np.arctan2(rel[:, 1], rel[:, 0]) - pose[2]))))
    return (d <= range_m) & (np.abs(b) <= fov_deg / 2)


def score_frame(acc, gt_ids: np.ndarray, gt_xy: np.ndarray, hyp_ids: np.ndarray, hyp_xy: np.ndarray,
                gate_m: float = 1.0, care: np.ndarray | None = None, frameid: int | None = None) -> None:
    """Add one frame to ``acc`` (a ``motmetrics.MOTAccumulator``): Euclidean distances gated at ``gate_m``.

    ``care``: ``(G,)`` bool, False for "don't care" ground truth (outside the perception area): hypotheses
    assigned to those (Hungarian on the gated distances over all ground truth) are dropped, and those ground
    truth objects are not scored.
    """
    gt_ids = np.asarray(gt_ids)
    hyp_ids = np.asarray(hyp_ids)
    gt_xy = np.asarray(gt_xy, dtype=np.float64).reshape(-1, 2)
    hyp_xy = np.asarray(hyp_xy, dtype=np.float64).reshape(-1, 2)
    care = np.ones(len(gt_ids), dtype=bool) if care is None else np.asarray(care, dtype=bool)
    D = np.linalg.norm(gt_xy[:, None, :] - hyp_xy[None, :, :], axis=-1) if len(gt_ids) and len(hyp_ids) else \
        np.zeros((len(gt_ids), len(hyp_ids)))
    D[D > gate_m] = np.nan
    keep_h = np.ones(len(hyp_ids), dtype=bool)
    if (~care).any() and D.size:
        cost = np.where(np.isnan(D), 1e6, D)
        r, c = linear_sum_assignment(cost)
        ok = cost[r, c] < 1e6
        keep_h[c[ok & ~care[r]]] = False
    D = D[care][:, keep_h]
    acc.update(gt_ids[care].tolist(), hyp_ids[keep_h].tolist(), D, frameid=frameid)


@dataclass
class RunResult:
    """Scores of one (scene, detector set) run plus what the figure needs."""

    metrics: dict
    track_history: dict = field(default_factory=dict)  # id -> (n, 3) array of t, x, y


def _gt_at(scene: OfficeScene, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Ground-truth ids, positions (linear interpolation) and robot pose at time ``t``."""
    i = int(np.clip(np.searchsorted(scene.t, t, side="right") - 1, 0, len(scene.t) - 2))
    w = (t - scene.t[i]) / (scene.t[i + 1] - scene.t[i])
    pres = scene.present[:, i] & scene.present[:, i + 1]
    xy = (1 - w) * scene.positions[:, i] + w * scene.positions[:, i + 1]
    pose = (1 - w) * scene.robot_pose[i] + w * scene.robot_pose[i + 1]
    pose[2] = scene.robot_pose[i, 2] + w * np.angle(np.exp(1j * (scene.robot_pose[i + 1, 2] - scene.robot_pose[i, 2])))
    ids = np.flatnonzero(pres)
    return ids, xy[ids], pose


def evaluate_run(scene: OfficeScene, stream: Sequence[Detections], config, score_hz: float = 10.0,
                 gate_m: float = 1.0, keep_history: bool = False) -> RunResult:
    """Feed ``stream`` (time-ordered detector messages; those of detectors not in ``config`` are skipped) to
    a fresh ``PeopleTracker(config)``, score it at ``score_hz`` against ``scene`` (see the module doc)."""
    import motmetrics as mm  # scoring only: the tracker itself runs without motmetrics

    if score_hz <= 0 or gate_m <= 0:
        raise ValueError(f"score_hz and gate_m must be positive, got {score_hz!r}, {gate_m!r}")
    tracker = PeopleTracker(config)
    names = set(tracker.config.detectors)
    msgs = [m for m in stream if m.detector in names]
    acc = mm.MOTAccumulator(auto_id=False)
    t_score = np.arange(scene.t[0] + 1.0 / score_hz, scene.t[-1] + 1e-9, 1.0 / score_hz)
    k = 0
    t_update = 0.0
    n_updates = 0
    history: dict[int, list] = {}
    ids_seen: set[int] = set()
    in_area: set[int] = set()
    entries = 0  # (re-)entries of people into the scored area
    hyp_xy: dict[tuple[int, int], np.ndarray] = {}
    for f, ts in enumerate(t_score):
        while k < len(msgs) and msgs[k].t <= ts:
            m = msgs[k]
            c0 = time.perf_counter()
            tracker.add_detections(m.detector, m.t, m.positions)
            t_update += time.perf_counter() - c0
            n_updates += 1
            k += 1
        tracker.predict(ts)
        hid, hxy, _ = tracker.arrays()
        ids_seen.update(hid.tolist())
        gid, gxy, pose = _gt_at(scene, ts)
        care = _in_roi(gxy, pose)
        now = set(gid[care].tolist())
        entries += len(now - in_area)
        in_area = now
        score_frame(acc, gid, gxy, hid, hxy, gate_m=gate_m, care=care, frameid=f)
        for i, xy in zip(hid.tolist(), hxy):
            hyp_xy[(f, i)] = xy
        if keep_history:
            for i, xy in zip(hid.tolist(), hxy):
                history.setdefault(i, []).append((ts, xy[0], xy[1]))
    s = mm.metrics.create().compute(acc, metrics=METRICS, name="run").iloc[0]
    ev = acc.mot_events
    fp = ev[ev["Type"] == "FP"]
    fp_xy = np.array([hyp_xy[(int(f), int(h))] for f, h in zip(fp.index.get_level_values(0), fp["HId"])])
    fp_xy = fp_xy.reshape(-1, 2)
    clutter = np.asarray(scene.clutter).reshape(-1, 2)
    near = (np.linalg.norm(fp_xy[:, None] - clutter[None], axis=-1).min(1) < CLUTTER_RADIUS_M) if len(clutter) \
        else np.zeros(len(fp_xy), dtype=bool)
    metrics = {
        "MOTA": float(s["mota"]),
        "MOTP_m": float(s["motp"]),
        "IDS": int(s["num_switches"]),
        "IDF1": float(s["idf1"]),
        "FP": int(s["num_false_positives"]),
        "FP_clutter": int(near.sum()),
        "FN": int(s["num_misses"]),
        "matches": int(s["num_matches"]),
        "gt_objects": int(s["num_unique_objects"]),
        "gt_entries": entries,
        "MT": int(s["mostly_tracked"]),
        "ML": int(s["mostly_lost"]),
        "frames": int(s["num_frames"]),
        "tracks_created": len(ids_seen),
        "updates": n_updates,
        "updates_per_s": n_updates / t_update if t_update > 0 else float("nan"),
    }
    return RunResult(metrics=metrics, track_history={i: np.array(v) for i, v in history.items()})


def run_all(seeds: Sequence[int] = (0, 1, 2), duration_s: float = 120.0, n_people: int = 6,
            sets: Sequence[str] | None = None, score_hz: float = 10.0, gate_m: float = 1.0,
            base_config: dict | None = None, verbose: bool = True, keep_first: bool = False):
    """Every detector set on every seed's scene. Returns the per-run table, and, with ``keep_first``, the
    first seed's scene, detections and per-set results (for the figure)."""
    sets = list(DETECTOR_SETS) if sets is None else list(sets)
    unknown = [s for s in sets if s not in DETECTOR_SETS]
    if unknown:
        raise ValueError(f"sets: unknown detector set(s) {unknown}; known: {list(DETECTOR_SETS)}")
    base = load_default_config() if base_config is None else base_config
    rows, first = [], None
    for seed in seeds:
        scene = make_office_scene(n_people=n_people, duration_s=duration_s, seed=seed)
        dets = detect_scene(scene, default_detectors(), seed=seed)
        stream = merge_streams(dets)
        per_set = {}
        for name in sets:
            detectors, alg = DETECTOR_SETS[name]
            cfg = tracker_config_for(detectors, alg, base)
            c0 = time.perf_counter()
            res = evaluate_run(scene, stream, cfg, score_hz, gate_m, keep_history=keep_first and first is None)
            wall = time.perf_counter() - c0
            algs = "/".join(sorted({cfg.detectors[d].matching_algorithm for d in detectors}))
            row = {"set": name, "matching": algs, "seed": seed, **res.metrics, "wall_s": wall}
            rows.append(row)
            per_set[name] = res
            if verbose:
                print(f"seed {seed} {name:12s} MOTA {row['MOTA']:6.3f} MOTP {row['MOTP_m']:.3f} m IDS {row['IDS']:3d} "
                      f"IDF1 {row['IDF1']:.3f} FP {row['FP']:4d} FN {row['FN']:4d} tracks {row['tracks_created']:3d} "
                      f"{row['updates_per_s']:.0f} upd/s ({wall:.1f} s)", flush=True)
        if keep_first and first is None:
            first = (scene, dets, per_set)
    return pd.DataFrame(rows), first


def summarise(df: pd.DataFrame) -> pd.DataFrame:
    """Per detector set: MOTA, MOTP, IDF1 and updates/s averaged over seeds; counts summed."""
    g = df.groupby("set", sort=False)
    mean = {c: (c, "mean") for c in ("MOTA", "MOTP_m", "IDF1", "updates_per_s")}
    total = {c: (c, "sum") for c in ("IDS", "FP", "FP_clutter", "FN", "gt_objects", "gt_entries", "MT", "ML",
                                     "tracks_created")}
    order = ["matching", "seeds", "MOTA", "MOTP_m", "IDS", "IDF1", "FP", "FP_clutter", "FN", "gt_objects",
             "gt_entries", "MT", "ML", "tracks_created", "updates_per_s"]
    out = g.agg(matching=("matching", "first"), seeds=("seed", "count"), **mean, **total)[order].reset_index()
    return out


def write_trajectories(result: RunResult, path: Path, chunk_size: int = 20, timeout_s: float = 2.0):
    """Stitch a run's track history into trajectories (seed 003 §II-D) through the incremental publisher and
    write them as CSV; returns (trajectories, chunks, mean length in metres)."""
    poses = sorted((float(t), int(tid), float(x), float(y)) for tid, h in result.track_history.items()
                   for t, x, y in h)
    st, chunks = TrajectoryStitcher(chunk_size=chunk_size, timeout_s=timeout_s), []
    for t, tid, x, y in poses:
        chunks += st.add(tid, t, (x, y))
    chunks += st.end_all()
    trajs = reassemble(chunks)
    rows = [{"track_id": tid, "uuid": track_uuid(tid), "t": t, "x": p[0], "y": p[1]}
            for tid, tr in sorted(trajs.items()) for t, p in zip(tr.t, tr.xy)]
    atomic_write_text(path, pd.DataFrame(rows, columns=["track_id", "uuid", "t", "x", "y"]).to_csv(index=False))
    lengths = [tr.length_m for tr in trajs.values()]
    return len(trajs), len(chunks), float(np.mean(lengths)) if lengths else 0.0
