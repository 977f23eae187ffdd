"""Seed 002 §5.3 / Table III on synthetic rooms: identity switches of the greedy 3D skeleton tracker.

The seed's sequences (2, 3, 4 people walking, interacting, occluding each other; ~3000 frames each) are not
available, so this module builds their synthetic stand-in:

* people: ``generate_sequence`` work sessions (INHARD17, 120 FPS) -> ``PANOPTIC15`` -> resampled to 30 FPS,
  re-centred and carried around one 6 m x 6 m room: each person works at a station for 4-12 s, then walks
  (mean 0.6-0.9 m/s, minimum-jerk profile, peak 1.1-1.7 m/s) to another free station; paths cross.
* detector-like corruption (``corrupt``), two presets (``PRESETS``), both with a per-frame shuffled order,
  Gaussian joint noise (1.5 cm per axis), joint dropout (10 %), whole-person misses from occlusion by a
  person nearer a camera at (0, -4.5, 2.5) m and random whole-person miss bursts (0.2 % start rate per
  person-frame). They differ in the occlusion test and the burst length:

  - ``stress``: occluded when a nearer person's pelvis is within 0.35 m of the line of sight in the floor
    plane (the camera's height ignored), bursts of 1-60 frames (up to 2 s while people walk): a person can
    reappear after more than tau frames or far from where they vanished; a harsh stress test;
  - ``seed_like``: occluded only when the root joint (neck) is hidden in 3D by a nearer person's body
    (the seed's Algorithm 1 drops a person exactly when the root is not seen), bursts of 1-5 frames only
    (the flicker of a per-frame detector); see ``_occluded`` and experiments/tracker/README.md.

``evaluate`` runs a tracker over a sequence and scores it with ``motmetrics``: ground truth = every person
of the room in every frame (clean poses), hypotheses = the detections with the tracker's IDs, distance =
Eq. 9 between the clean ground-truth skeleton and the detection (gated at 0.5 m). IDS = motmetrics'
``num_switches``; Norm. IDS = IDS / TP / F as in Table III's caption (TP = tracked people, F = frames).
It also sorts the identity changes by cause (``switch_causes``).

The table (runs, summary, per-frame timing): ``hriml-bench tracker`` (:mod:`hriml.bench.tracker`, writes
``experiments/tracker/``).
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from hriml.data.sequence import resample
from hriml.data.synthetic import generate_sequence, make_subjects, minimum_jerk
from hriml.perception.skeleton_tracker import SkeletonTracker, correspondence_cost_matrix
from hriml.skeleton import PANOPTIC15

__all__ = ["PRESETS", "CAUSES", "TrackingSequence", "make_room_sequence", "corrupt", "switch_causes", "evaluate"]

PELVIS = PANOPTIC15.index("pelvis")
NECK = PANOPTIC15.index("neck")  # the seed's root joint (§3.2, Algorithm 1)
NOSE = PANOPTIC15.index("nose")
CAMERA = np.array([0.0, -4.5, 2.5])
PRESETS = {  # corrupt() keyword arguments; see the module docstring and experiments/tracker/README.md
    "stress": {"burst_rate": 0.002, "burst_frames": (1, 60), "occlusion_model": "floor"},
    "seed_like": {"burst_rate": 0.002, "burst_frames": (1, 5), "occlusion_model": "root"},
}


@dataclass
class TrackingSequence:
    """A multi-person sequence: clean ground truth plus per-frame detections.

    ``gt``: ``(P, T, 15, 3)`` PANOPTIC15 world-frame metres; ``frames[t]``: ``(K_t, 15, 3)`` detections (NaN =
    dropped joint), shuffled; ``frame_gt[t]``: ``(K_t,)`` ground-truth person index of each detection.
    """

    gt: np.ndarray
    frames: list[np.ndarray]
    frame_gt: list[np.ndarray]
    fps: float
    meta: dict = field(default_factory=dict)

    @property
    def n_people(self) -> int:
        return self.gt.shape[0]

    def __len__(self) -> int:
        return self.gt.shape[1]


def _walk_offsets(rng: np.random.Generator, n_people: int, n: int, fps: float, room: float = 6.0) -> np.ndarray:
    """Floor-plane offsets ``(P, T, 3)``: work at a station 4-12 s, walk to another free station, repeat."""
    h = room / 2 - 0.5
    stations = np.array([[x, y, 0.0] for x in np.linspace(-h, h, 4) for y in np.linspace(-h, h, 4)])
    stations[:, :2] += rng.uniform(-0.2, 0.2, (len(stations), 2))
    at = list(rng.choice(len(stations), n_people, replace=False))
    out = np.zeros((n_people, n, 3))
    plan = [[] for _ in range(n_people)]  # per person: (t0, t1, from, to)
    t_next = rng.uniform(2.0, 12.0, n_people)
    T = n / fps
    pos_idx = list(at)
    events = []
    while True:
        p = int(np.argmin(t_next))
        t0 = t_next[p]
        if t0 >= T:
            break
        free = [s for s in range(len(stations)) if s not in pos_idx]
        dst = int(rng.choice(free))
        a, b = stations[pos_idx[p]], stations[dst]
        dur = max(np.linalg.norm(b - a) / rng.uniform(0.6, 0.9), 1.0)  # mean speed; peak = 1.875 x mean
        plan[p].append((t0, t0 + dur, a, b))
        events.append((p, t0, dur))
        pos_idx[p] = dst
        t_next[p] = t0 + dur + rng.uniform(4.0, 12.0)
    t = np.arange(n) / fps
    for p in range(n_people):
        cur = np.broadcast_to(stations[at[p]], (n, 3)).copy()
        for t0, t1, a, b in plan[p]:
            s = minimum_jerk((t - t0) / (t1 - t0))[:, None]
            m = t >= t0
            cur[m] = (a + s * (b - a))[m]
        out[p] = cur
    return out


def make_room_sequence(n_people: int, seed: int = 0, n_frames: int = 3000, fps: float = 30.0) -> np.ndarray:
    """Clean ground truth ``(P, T, 15, 3)``: ``n_people`` synthetic workers walking/working in one room."""
    if not 1 <= n_people <= 16:
        raise ValueError(f"make_room_sequence: n_people must be in 1..16, got {n_people}")
    rng = np.random.default_rng(seed)
    subjects = make_subjects(16, seed=seed)
    pick = rng.choice(16, n_people, replace=False)
    duration = n_frames / fps + 0.5
    offsets = _walk_offsets(rng, n_people, n_frames, fps)
    gt = np.empty((n_people, n_frames, PANOPTIC15.n_joints, 3), dtype=np.float32)
    for k, i in enumerate(pick):
        seq = generate_sequence(subjects[i], rng, duration_s=duration, fps=120.0)  # INHARD17 at 120 FPS
        seq = resample(seq.to_layout("PANOPTIC15"), fps)  # named steps: layout, then 120 -> 30 FPS
        poses = seq.poses[:n_frames].astype(np.float64)
        poses[..., :2] -= seq.meta["world_origin"][:2]  # re-centre the worker, keep his heading
        gt[k] = poses + offsets[k][:, None, :]
    return gt


def _occluded(gt: np.ndarray, radius: float = 0.35, model: str = "floor") -> np.ndarray:
    """``(P, T)`` True where a person is hidden by a nearer one (camera ``CAMERA``).

    ``model="floor"``: a nearer person's pelvis lies within ``radius`` of the camera's line of sight to this
    person's pelvis, in the floor plane (the camera's height ignored: a person behind another is hidden
    whatever the distance between them). ``model="root"``: the seed's Algorithm 1 criterion, a person is
    lost only when the root joint (neck) is not seen: the 3D line of sight to the neck passes through a
    nearer person's body, a vertical column around that person's pelvis of half-width 0.25 m up to their
    neck and 0.12 m (the head) up to 0.12 m above their nose. ``radius`` is used by ``"floor"`` only.
    """
    if model not in ("floor", "root"):
        raise ValueError(f"_occluded: model must be 'floor' or 'root', got {model!r}")
    P = gt.shape[0]
    pel = gt[:, :, PELVIS, :2] - CAMERA[:2]  # (P, T, 2) occluders' axes, camera-relative floor plane
    tgt = gt[:, :, NECK] - CAMERA if model == "root" else np.concatenate([pel, np.zeros(pel.shape[:2] + (1,))], -1)
    dist = np.linalg.norm(tgt[..., :2], axis=-1)  # floor-plane distance camera -> target point
    occ = np.zeros(gt.shape[:2], dtype=bool)
    for j in range(P):
        u = tgt[j, :, :2] / dist[j][:, None]
        for i in range(P):
            if i == j:
                continue
            along = (pel[i] * u).sum(-1)
            perp = np.abs(pel[i, :, 0] * u[:, 1] - pel[i, :, 1] * u[:, 0])
            between = (along > 0.3) & (along < dist[j] - 0.3)
            if model == "floor":
                occ[j] |= between & (perp < radius)
                continue
            z = CAMERA[2] + along / dist[j] * tgt[j, :, 2]  # height of the line of sight at the occluder
            torso = (perp < 0.25) & (z < gt[i, :, NECK, 2])
            head = (perp < 0.12) & (z < gt[i, :, NOSE, 2] + 0.12)
            occ[j] |= between & (torso | head)
    return occ


def corrupt(
    gt: np.ndarray,
    seed: int = 0,
    fps: float = 30.0,
    noise_m: float = 0.015,
    joint_dropout: float = 0.10,
    burst_rate: float = 0.002,
    burst_frames: tuple[int, int] = (1, 60),
    occlusion: bool = True,
    occlusion_model: str = "floor",
) -> TrackingSequence:
    """Detector-like detections of clean ``gt`` ``(P, T, N, 3)`` (see the module docstring)."""
    gt = np.asarray(gt, dtype=np.float64)
    if gt.ndim != 4 or gt.shape[-1] != 3:
        raise ValueError(f"corrupt: gt must be (P, T, N, 3), got {gt.shape}")
    rng = np.random.default_rng(seed + 7919)
    P, T, N, _ = gt.shape
    visible = ~_occluded(gt, model=occlusion_model) if occlusion else np.ones((P, T), dtype=bool)
    n_occ = int((~visible).sum())
    for p in range(P):
        starts = np.flatnonzero(rng.random(T) < burst_rate)
        for s in starts:
            visible[p, s : s + rng.integers(burst_frames[0], burst_frames[1] + 1)] = False
    det = gt + rng.normal(0.0, noise_m, gt.shape)
    det[rng.random((P, T, N)) < joint_dropout] = np.nan
    frames, frame_gt = [], []
    for t in range(T):
        who = rng.permutation(np.flatnonzero(visible[:, t]))
        frames.append(det[who, t].astype(np.float32))
        frame_gt.append(who)
    meta = {"visible": visible, "occluded_person_frames": n_occ, "missed_person_frames": int((~visible).sum())}
    return TrackingSequence(gt=gt.astype(np.float32), frames=frames, frame_gt=frame_gt, fps=fps, meta=meta)


CAUSES = ("beyond_tau", "beyond_zeta", "swap", "jump")


def switch_causes(ids: Sequence[np.ndarray], sequence: TrackingSequence, tau: int) -> dict:
    """Sort each person's identity changes by cause, from the true person of every detection
    (``sequence.frame_gt``) and the IDs ``ids[t]`` a tracker gave them. Per person, a change is counted
    when a detection's ID differs from the ID of that person's previous detection:

    ``beyond_tau``: a fresh ID after more than ``tau`` frames unseen (out of the search scope);
    ``beyond_zeta``: a fresh ID after a miss within ``tau`` frames (re-acquired, but Eq. 9 >= zeta_min:
    the person moved while missed); ``swap``: an ID that another person held before (two people within
    zeta_min); ``jump``: a fresh ID with no miss (Eq. 9 >= zeta_min between consecutive frames).
    These are counted on the true correspondence, so their sum can differ a little from motmetrics' IDS.
    """
    out = dict.fromkeys(CAUSES, 0)
    owner: dict[int, int] = {}  # id -> the person who got it first
    last: dict[int, tuple[int, int]] = {}  # person -> (frame, id) of its previous detection
    for t, (idt, who) in enumerate(zip(ids, sequence.frame_gt)):
        for pid, p in zip(np.asarray(idt).tolist(), np.asarray(who).tolist()):
            if pid < 0:
                continue
            first = pid not in owner
            owner.setdefault(pid, p)
            if p in last and last[p][1] != pid:
                lag = t - last[p][0]
                if not first and owner[pid] != p:
                    out["swap"] += 1
                elif lag > tau:
                    out["beyond_tau"] += 1
                elif lag > 1:
                    out["beyond_zeta"] += 1
                else:
                    out["jump"] += 1
            last[p] = (t, pid)
    return out


def evaluate(tracker: SkeletonTracker, sequence: TrackingSequence, max_cost: float = 0.5) -> dict:
    """Run ``tracker`` (reset first) over ``sequence``; score with ``motmetrics``.

    Returns ``IDS`` (motmetrics ``num_switches``), ``norm_IDS`` = IDS / TP / F (Table III), ``F``, ``TP``,
    ``MOTA``, ``IDF1``, ``misses``, ``false_positives``, ``n_ids`` (distinct IDs issued), the causes of the
    identity changes (``switch_causes``, as ``ids_<cause>``) and the tracker's per-frame time
    (``ms_per_frame`` mean, ``ms_per_frame_p95``).
    """
    import motmetrics as mm  # scoring only: the tracker itself runs without motmetrics

    tracker.reset()
    acc = mm.MOTAccumulator(auto_id=True)
    gt = sequence.gt
    P = gt.shape[0]
    gt_present = np.isfinite(gt).all(-1)
    gt_ids = list(range(P))
    times = np.empty(len(sequence))
    issued: set[int] = set()
    all_ids = []
    for t, det in enumerate(sequence.frames):
        t0 = time.perf_counter()
        ids = tracker.update(det)
        times[t] = time.perf_counter() - t0
        all_ids.append(ids)
        keep = ids >= 0
        issued.update(ids[keep].tolist())
        det = det[keep]
        if len(det):
            D = correspondence_cost_matrix(gt[:, t], det, gt_present[:, t], np.isfinite(det).all(-1))  # Eq. 9
            D[~(D < max_cost)] = np.nan
        else:
            D = np.empty((P, 0))
        acc.update(gt_ids, ids[keep].tolist(), D)
    mh = mm.metrics.create()
    s = mh.compute(
        acc, metrics=["num_frames", "num_switches", "mota", "idf1", "num_misses", "num_false_positives"], name="seq"
    ).iloc[0]
    F = int(s["num_frames"])
    ids_ = int(s["num_switches"])
    return {
        "F": F,
        "TP": P,
        "IDS": ids_,
        "norm_IDS": ids_ / P / F,
        "MOTA": float(s["mota"]),
        "IDF1": float(s["idf1"]),
        "misses": int(s["num_misses"]),
        "false_positives": int(s["num_false_positives"]),
        "n_ids": len(issued),
        **{f"ids_{k}": v for k, v in switch_causes(all_ids, sequence, tracker.tau).items()},
        "ms_per_frame": float(times.mean() * 1e3),
        "ms_per_frame_p95": float(np.percentile(times, 95) * 1e3),
    }
