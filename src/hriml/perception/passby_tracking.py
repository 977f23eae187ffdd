"""The robot's view of a pass-by (seed 003 §III): simulated detectors -> the people tracker -> the followed person.

Used by ``hriml-train task=qtc_hmm`` (its tracked test chains, :func:`hriml.training.qtc_hmm_task.tracked_chain`)
and frame by frame by ``hriml-replay scenario=passby_online`` (:mod:`hriml.sim.passby_replay`).

- :func:`make_detectors`: the detectors named in a config (``leg_detector``, ``upper_body_detector``).
- :func:`default_tracker_config`: the seed's tracker keys (``conf/people_tracker/default.yaml``).
- :func:`detector_messages`: every detector's messages of a robot-human pass-by, merged in time order.
- :class:`Encounter`, :func:`simulated_encounter`: what the online loop needs of one encounter (frame times, the
  robot's pose, the detector messages, the labels that score it), from the simulation or from a recording.
- :func:`feed`, :class:`PersonFollower`, :func:`follow_person`: the tracker run over the messages and the
  person the robot interacts with, read at every grid time.
"""

from __future__ import annotations

from dataclasses import dataclass
from importlib.resources import files

import numpy as np
from omegaconf import OmegaConf

from hriml.data.passby_scene import robot_pose_on, time_grid
from hriml.sensing.people_detectors import Detections, LegDetector, UpperBodyDetector, detect, merge_streams

__all__ = ["make_detectors", "default_tracker_config", "detector_messages", "feed", "PersonFollower",
           "follow_person", "DETECTORS", "Encounter", "simulated_encounter"]

#: The detectors a config may name, and what builds each.
DETECTORS = {"leg_detector": LegDetector, "upper_body_detector": UpperBodyDetector}


def make_detectors(names) -> list:
    """The detector specs named ``names`` (a non-empty list of :data:`DETECTORS` keys)."""
    bad = [n for n in names if n not in DETECTORS]
    if bad or not names:
        raise ValueError(f"qtc_hmm.detectors: expected a non-empty list of {sorted(DETECTORS)}, got {list(names)}")
    return [DETECTORS[n]() for n in names]


def default_tracker_config() -> dict:
    """The people tracker's default config (``hriml/conf/people_tracker/default.yaml``, the seed's keys)."""
    path = files("hriml.conf") / "people_tracker" / "default.yaml"
    return OmegaConf.to_container(OmegaConf.load(str(path)), resolve=True)


def detector_messages(pb, detectors, clutter: np.ndarray, seed: int):
    """Every detector's messages of a robot-human pass-by, merged in time order."""
    streams = [detect(spec, pb.t, pb.k[None], pb.robot_pose, clutter=clutter, seed=np.random.default_rng([seed, i]))
               for i, spec in enumerate(detectors)]
    return merge_streams(*streams)


@dataclass
class Encounter:
    """One robot-human encounter as the robot's online loop sees it: frame times ``grid`` ``(F,)`` s, the robot's
    ``pose`` ``(F, 3)`` (x, y, yaw; world frame) at them, the detectors' messages ``msgs`` (time-ordered
    :class:`~hriml.sensing.people_detectors.Detections`), and what scores the loop: ``labels`` (``class``,
    ``side``, ``timing``), ``t_closest`` (s, when the two are level) and ``onset`` (s, the person's
    circumvention onset)."""

    grid: np.ndarray
    pose: np.ndarray
    msgs: list[Detections]
    labels: dict
    t_closest: float
    onset: float


def simulated_encounter(pb, detectors, clutter: np.ndarray, seed: int, rate_hz: float) -> Encounter:
    """The :class:`Encounter` of a simulated robot-human pass-by ``pb`` seen by ``detectors`` at ``rate_hz``."""
    grid = time_grid(pb.t, rate_hz)
    return Encounter(grid, robot_pose_on(pb, grid), detector_messages(pb, detectors, clutter, seed), dict(pb.labels),
                     float(pb.t_closest), float(pb.onset_k))


class PersonFollower:
    """Which track is the person the robot interacts with: among the confirmed tracks moving faster than
    ``min_speed`` m/s (a static track is clutter or a bystander) and ahead of the robot (within
    ``ahead_deg`` / 2 of its heading), the nearest, kept while it lives. :meth:`step` reads the tracker after
    its messages up to a frame's time; ``robot_pose`` is (x, y, yaw), world frame."""

    def __init__(self, min_speed: float = 0.3, ahead_deg: float = 120.0):
        self.min_speed = float(min_speed)
        self.half_cos = float(np.cos(np.radians(ahead_deg) / 2))
        self.followed: int | None = None

    def step(self, tracker, robot_pose: np.ndarray) -> np.ndarray | None:
        ids, xy, vxy = tracker.arrays()
        if self.followed is None or self.followed not in ids:
            rel = xy - robot_pose[:2]
            dist = np.linalg.norm(rel, axis=1)
            heading = np.array([np.cos(robot_pose[2]), np.sin(robot_pose[2])])
            ok = (np.linalg.norm(vxy, axis=1) > self.min_speed) & (rel @ heading >= self.half_cos * dist)
            self.followed = int(ids[ok][np.argmin(dist[ok])]) if ok.any() else None
        return None if self.followed is None else xy[int(np.flatnonzero(ids == self.followed)[0])]


def feed(tracker, msgs, j: int, t: float) -> int:
    """Give ``tracker`` the messages ``msgs[j:]`` stamped up to ``t``, then predict it to ``t``; returns the
    index of the first message left."""
    while j < len(msgs) and msgs[j].t <= t:
        m = msgs[j]
        tracker.add_detections(m.detector, m.t, m.positions)
        j += 1
    tracker.predict(float(t))
    return j


def follow_person(tracker, grid: np.ndarray, msgs, robot_pose: np.ndarray) -> np.ndarray:
    """Run ``tracker`` over the time-ordered detector messages ``msgs`` and read the followed person's
    position (:class:`PersonFollower`) at every ``grid`` time (``robot_pose`` ``(len(grid), 3)``):
    ``(len(grid), 2)``, NaN where none."""
    out = np.full((len(grid), 2), np.nan)
    follower, j = PersonFollower(), 0
    for i, tg in enumerate(grid):
        j = feed(tracker, msgs, j, tg)
        xy = follower.step(tracker, robot_pose[i])
        if xy is not None:
            out[i] = xy
    return out
