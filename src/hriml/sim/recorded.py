"""A recorded repetition of a robot test run again: ``hriml-replay from_recording=<file>``.

``hriml-replay ... record=out.mcap`` (:mod:`hriml.sim.record`) writes one repetition as ROS 2 messages: what the
rig delivered (``/hriml/sensed/joints``: header stamp = capture time, receive time = arrival), the true joints at
the capture times (``/hriml/truth/joints``), the whole true motion (``/hriml/truth/motion``) and a JSON
``/hriml/meta`` (scenario, variant, repetition, layout, what the controller is told). :func:`read_recording`
turns such a file (or a rosbag2 folder, ``.db3`` or ROS 1 ``.bag`` with the same topics, read through
:mod:`hriml.data.rosbag`) back into the :class:`~hriml.sim.scenarios.Truth` and the
:class:`~hriml.sensing.Observation` that :meth:`~hriml.sim.scenarios.Scenario.run_recorded` runs every predictor
on: other models over the very frames the robot saw. A joint is detected (confidence 1) where its position is
finite, as the rig writes it.

:func:`read_passby_recording` does the same for ``scenario=passby_online``: each recorded encounter's detector
messages (on the tracker config's topics, :func:`hriml.data.rosbag.read_detections`), the robot's pose per frame
and the labels of its meta message, as the :class:`~hriml.perception.passby_tracking.Encounter` that the online
pass-by loop runs on, on the encounter's own clock again.

Times come back from whole nanoseconds, so they can differ from the simulation's floats by up to 0.5 ns; the
tables of a replayed recording equal the original run's at every printed digit (``tests/test_recorded.py``).
"""

from __future__ import annotations

import json
import os

import numpy as np

from hriml.data.rosbag import BagError, read_detections, read_planar_poses, read_pose_arrays, read_strings
from hriml.perception.passby_tracking import Encounter
from hriml.sensing import Observation
from hriml.sensing.people_detectors import Detections
from hriml.sim.record import PASSBY_GAP_S, PASSBY_TOPICS, TOPICS
from hriml.sim.scenarios import Truth
from hriml.skeleton import get_layout

__all__ = ["read_recording", "read_passby_recording"]

META_KEYS = ("scenario", "variant", "rep", "layout", "info")


def _meta(path, scenario: str) -> dict:
    """The recording's ``/hriml/meta``, checked against the scenario that will run it."""
    texts = read_strings(path, TOPICS["meta"], key="the recording's meta topic")
    try:
        meta = json.loads(texts[0][1]) if len(texts) == 1 else None
    except json.JSONDecodeError:
        meta = None
    if not isinstance(meta, dict) or any(k not in meta for k in META_KEYS):
        raise BagError(f"from_recording: {path}: expected one JSON message on {TOPICS['meta']} with keys "
                       f"{list(META_KEYS)} (as hriml-replay record=... writes it)")
    if meta["scenario"] != scenario:
        raise ValueError(f"from_recording: {path} is a recording of scenario {meta['scenario']!r}, but the "
                         f"configured scenario is {scenario!r} (set scenario= to the recorded one)")
    return meta


def _frames(path, topic: str, n_joints: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(stamps s, receive times s, positions (N, J, 3))`` of a joints topic, in receive order."""
    stamp_ns, pos = read_pose_arrays(path, topic, stamps="header", key=topic)
    log_ns, _ = read_pose_arrays(path, topic, stamps="log", key=topic)
    bad = next((i for i, p in enumerate(pos) if len(p) != n_joints), None)
    if bad is not None or not pos:
        raise BagError(f"from_recording: {path}: {topic} needs messages of {n_joints} poses each (the recorded "
                       f"layout), message {bad} has {len(pos[bad]) if bad is not None else 'none'}")
    return stamp_ns * 1e-9, log_ns * 1e-9, np.stack(pos)


def read_recording(path: str | os.PathLike, scenario: str) -> tuple[Truth, Observation]:
    """The recorded repetition in ``path`` as ``(truth, observation)``; ``scenario`` is the name of the scenario
    that runs it (``hand_following``, ``danger_zone_enter``, ...), which must be the recorded one."""
    meta = _meta(path, scenario)
    layout = get_layout(meta["layout"])
    capture, arrival, joints = _frames(path, TOPICS["sensed"], layout.n_joints)
    truth_t, _, truth_joints = _frames(path, TOPICS["truth"], layout.n_joints)
    motion_t, _, motion = _frames(path, TOPICS["motion"], layout.n_joints)
    if not np.array_equal(truth_t, capture):
        raise BagError(f"from_recording: {path}: {TOPICS['truth']} is not stamped at the capture times of "
                       f"{TOPICS['sensed']}")
    if (np.diff(motion_t) <= 0).any() or not np.isfinite(motion).all():
        raise BagError(f"from_recording: {path}: {TOPICS['motion']} must be finite and strictly increasing in time")
    valid = np.isfinite(joints).all(axis=-1)
    obs = Observation(capture_t=capture, arrival_t=arrival, joints=joints.astype(np.float32),
                      confidence=valid.astype(np.float32), truth=truth_joints.astype(np.float32),
                      layout=layout.name)
    truth = Truth(str(meta["variant"]), int(meta["rep"]), motion_t, motion.astype(np.float32),
                  {k: float(v) for k, v in meta["info"].items()})
    return truth, obs


PASSBY_META_KEYS = ("scenario", "encounter", "repetition", "labels", "t_closest", "onset", "offset", "start", "end")


def _passby_metas(path) -> list[dict]:
    """The encounters' meta messages, checked."""
    metas = []
    for _, text in read_strings(path, PASSBY_TOPICS["meta"], key="the recording's meta topic"):
        try:
            meta = json.loads(text)
        except json.JSONDecodeError:
            meta = None
        if not isinstance(meta, dict) or any(k not in meta for k in PASSBY_META_KEYS):
            raise BagError(f"from_recording: {path}: expected JSON messages on {PASSBY_TOPICS['meta']} with keys "
                           f"{list(PASSBY_META_KEYS)} (as hriml-replay scenario=passby_online record=... writes them)")
        if meta["scenario"] != "passby_online":
            raise ValueError(f"from_recording: {path} is a recording of scenario {meta['scenario']!r}, not of "
                             "passby_online")
        metas.append(meta)
    return metas


def read_passby_recording(path: str | os.PathLike, detector_topics: dict[str, str]) -> list[tuple[Encounter, int]]:
    """Every recorded pass-by encounter in ``path`` as ``(encounter, repetition)``, in recorded order;
    ``detector_topics``: ``{detector: topic}`` of the tracker config that will track them."""
    metas = _passby_metas(path)
    msgs = read_detections(path, detector_topics)
    t_ns, pose = read_planar_poses(path, PASSBY_TOPICS["robot"], key="the robot's pose topic")
    t = t_ns * 1e-9
    out = []
    for meta in metas:
        lo, hi, o = meta["start"] - PASSBY_GAP_S / 2, meta["end"] + PASSBY_GAP_S / 2, meta["offset"]
        frames = (t >= lo) & (t <= hi)
        if not frames.any():
            raise BagError(f"from_recording: {path}: encounter {meta['encounter']} has no {PASSBY_TOPICS['robot']} "
                           "messages")
        mine = [Detections(m.t - o, m.detector, m.positions, m.source) for m in msgs if lo <= m.t <= hi]
        enc = Encounter(t[frames] - o, pose[frames], mine, dict(meta["labels"]), float(meta["t_closest"]),
                        float(meta["onset"]))
        out.append((enc, int(meta["repetition"])))
    return out
