"""The simulated loop's inputs and outputs as ROS 2 messages in one MCAP file (``hriml-replay ... record=out.mcap``).

An MCAP of the ``ros2`` profile (``mcap`` + ``mcap-ros2-support``: CDR messages, ``ros2msg`` schemas with the
standard definitions of rosbags' type store), so Foxglove opens it and ``ros2 bag play`` / rosbags /
:mod:`hriml.data.rosbag` read it. Every stamp is the simulation clock (seconds from the start of the repetition,
as nanoseconds), frame ``world`` (z up, metres). What :func:`replay_messages` writes for one repetition
(the first one traced; ``<p>`` = each predictor's name):

``/hriml/sensed/joints`` (``geometry_msgs/msg/PoseArray``)
    each frame the rig delivers, one pose per joint of the scenario's layout (NaN = missed), header stamp the
    capture time, logged at its arrival time (capture + the detector's lag): the loop's input.
``/hriml/truth/joints`` (``PoseArray``)
    the true joint centres at the capture times.
``/hriml/truth/motion`` (``PoseArray``)
    the true motion the loop is scored against, every sample of the simulation's truth (120 Hz).
``/hriml/meta`` (``std_msgs/msg/String``, one message at the start)
    JSON: ``scenario``, ``variant``, ``rep``, ``layout`` and what the controller was told (``info``: when the hand
    starts to move, ...). With the two truth topics it makes the file a repetition that ``hriml-replay
    from_recording=<file>`` runs again, with any predictors (:mod:`hriml.sim.recorded`).
``/hriml/<p>/prediction`` (``PoseArray``)
    per control tick where the stream gave a forecast, the tracked joint ``lead_s`` after the tick (one pose per
    horizon; the loop asks for one), stamped at the tick.
``/hriml/<p>/ee_target`` (``geometry_msgs/msg/PoseStamped``)
    the robot's command per tick: the end effector's commanded position (hand following: the follower's; the
    danger zone: the fixed end effector).
``/hriml/<p>/protective_stop`` (``std_msgs/msg/Bool``, danger zone only)
    per tick, whether the robot is stopped: from the reaction (the first zone event) on when the hand enters,
    until it when the hand leaves (what the reaction-time tables measure).

:func:`passby_messages` writes ``hriml-replay scenario=passby_online record=out.mcap``: every encounter one after
the other on one clock (:data:`PASSBY_GAP_S` apart), each detector's messages on its topic as the seed's tracker
subscribes to it (``PoseArray``; the topics of the tracker config), the robot's pose (``/robot_pose``,
``PoseStamped`` with its yaw), the tracker's tracks (``/people_tracker/pose_array``) and the decided side
(``/hriml/passby/side``, ``String``) per frame, and a JSON ``/hriml/meta`` per encounter (labels, closest
approach, onset, the clock's offset), which ``from_recording=`` reads back (:mod:`hriml.sim.recorded`).

:func:`tracks_message` makes a people tracker's tracks (``PeopleTracker.arrays()``) a ``PoseArray`` (position,
heading along the velocity). :func:`write_mcap` writes any such messages atomically (a temporary file beside
the target, then renamed: a crash leaves no half file).
"""

from __future__ import annotations

import json
import math
import os
import re
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from mcap_ros2.writer import Writer
from rosbags.typesys import Stores, get_typestore

from hriml.files import atomic_path

__all__ = ["Message", "TOPICS", "pose_array", "pose_stamped", "bool_message", "string_message", "tracks_message",
           "write_mcap", "replay_messages", "passby_messages", "PASSBY_TOPICS", "PASSBY_GAP_S"]

POSE_ARRAY, POSE_STAMPED, BOOL = "geometry_msgs/msg/PoseArray", "geometry_msgs/msg/PoseStamped", "std_msgs/msg/Bool"
STRING = "std_msgs/msg/String"
#: The topics of :func:`replay_messages` (``{p}``: a predictor's name as a ROS name).
TOPICS = {"sensed": "/hriml/sensed/joints", "truth": "/hriml/truth/joints", "motion": "/hriml/truth/motion",
          "meta": "/hriml/meta", "prediction": "/hriml/{p}/prediction",
          "ee_target": "/hriml/{p}/ee_target", "protective_stop": "/hriml/{p}/protective_stop"}


@dataclass(frozen=True)
class Message:
    """One ROS 2 message to write: ``topic``, ``msgtype`` (``pkg/msg/Name``), receive time ``log_ns``, fields."""

    topic: str
    msgtype: str
    log_ns: int
    data: dict


def _ns(t_s: float) -> int:
    """Seconds of the simulation clock as whole nanoseconds (>= 0: MCAP times are unsigned)."""
    if not (math.isfinite(t_s) and t_s >= 0):
        raise ValueError(f"record: a stamp must be a finite time >= 0 s on the simulation clock, got {t_s!r}")
    return int(round(float(t_s) * 1e9))


def _header(t_s: float, frame: str) -> dict:
    sec, nanosec = divmod(_ns(t_s), 1_000_000_000)
    return {"stamp": {"sec": sec, "nanosec": nanosec}, "frame_id": frame}


def _pose(p, yaw: float | None = None) -> dict:
    q = (0.0, 0.0, 0.0, 1.0) if yaw is None else (0.0, 0.0, math.sin(yaw / 2), math.cos(yaw / 2))
    return {"position": dict(zip("xyz", map(float, p))), "orientation": dict(zip("xyzw", q))}


def pose_array(topic: str, t_s: float, points: np.ndarray, frame: str = "world", log_s: float | None = None,
               yaws: Sequence[float] | None = None) -> Message:
    """A ``PoseArray`` of ``points`` ``(K, 3)`` stamped ``t_s`` (logged at ``log_s``, default ``t_s``)."""
    yaws = [None] * len(points) if yaws is None else yaws
    data = {"header": _header(t_s, frame), "poses": [_pose(p, y) for p, y in zip(points, yaws)]}
    return Message(topic, POSE_ARRAY, _ns(t_s if log_s is None else log_s), data)


def pose_stamped(topic: str, t_s: float, point, frame: str = "world", yaw: float | None = None) -> Message:
    """A ``PoseStamped`` at ``point`` ``(3,)``, turned by ``yaw`` about z (default: identity orientation)."""
    return Message(topic, POSE_STAMPED, _ns(t_s), {"header": _header(t_s, frame), "pose": _pose(point, yaw)})


def bool_message(topic: str, t_s: float, value: bool) -> Message:
    return Message(topic, BOOL, _ns(t_s), {"data": bool(value)})


def string_message(topic: str, t_s: float, text: str) -> Message:
    return Message(topic, STRING, _ns(t_s), {"data": str(text)})


def tracks_message(topic: str, t_s: float, xy: np.ndarray, vxy: np.ndarray, height_m: float = 0.0,
                   frame: str = "world") -> Message:
    """A people tracker's tracks at ``t_s`` (``xy``, ``vxy`` ``(K, 2)``, in id order, as ``PeopleTracker.arrays()``)
    as a ``PoseArray``: position ``(x, y, height_m)``, heading along the velocity (the STRANDS tracker's output)."""
    xy, vxy = np.asarray(xy, dtype=np.float64).reshape(-1, 2), np.asarray(vxy, dtype=np.float64).reshape(-1, 2)
    points = np.column_stack([xy, np.full(len(xy), float(height_m))])
    return pose_array(topic, t_s, points, frame, yaws=np.arctan2(vxy[:, 1], vxy[:, 0]).tolist())


def write_mcap(path: str | os.PathLike, messages: Iterable[Message]) -> Path:
    """Write ``messages`` (in receive-time order) to the MCAP file ``path`` atomically; return the path."""
    path = Path(path)
    if path.suffix.lower() != ".mcap":
        raise ValueError(f"record={path}: expected a file name ending in .mcap")
    store = get_typestore(Stores.LATEST)
    with atomic_path(path) as tmp:
        with open(tmp, "wb") as f:
            writer = Writer(f)
            schemas: dict = {}
            for m in sorted(messages, key=lambda m: m.log_ns):
                if m.msgtype not in schemas:  # the standard definition as ros2msg text, dependencies appended
                    text = store.generate_msgdef(m.msgtype, ros_version=2)[0]
                    schemas[m.msgtype] = writer.register_msgdef(m.msgtype, text)
                writer.write_message(m.topic, schemas[m.msgtype], m.data, log_time=m.log_ns, publish_time=m.log_ns)
            writer.finish()
    return path


#: Topics of a pass-by recording besides the detectors' (which come from the tracker config).
PASSBY_TOPICS = {"robot": "/robot_pose", "tracks": "/people_tracker/pose_array", "side": "/hriml/passby/side",
                 "meta": "/hriml/meta"}
PASSBY_GAP_S = 1.0  # s between one recorded encounter's last message and the next one's first


def _passby_encounter(e: int, enc, frames: list, rep: int, o: float, detector_topics: dict) -> list[Message]:
    """One encounter's messages, its times shifted by ``o`` s."""
    start = min([float(enc.grid[0])] + [float(m.t) for m in enc.msgs[:1]])
    meta = {"scenario": "passby_online", "encounter": e, "repetition": int(rep), "labels": dict(enc.labels),
            "t_closest": float(enc.t_closest), "onset": float(enc.onset), "offset": o, "start": start + o,
            "end": float(enc.grid[-1]) + o}
    out = [string_message(PASSBY_TOPICS["meta"], start + o, json.dumps(meta))]
    for m in enc.msgs:
        out.append(pose_array(detector_topics[m.detector], m.t + o, np.column_stack([m.positions,
                                                                                     np.zeros(len(m.positions))])))
    for (x, y, yaw), tg, f in zip(enc.pose, enc.grid, frames):
        _, xy, vxy = f["tracks"]
        out += [pose_stamped(PASSBY_TOPICS["robot"], tg + o, (x, y, 0.0), yaw=float(yaw)),
                tracks_message(PASSBY_TOPICS["tracks"], tg + o, xy, vxy),
                string_message(PASSBY_TOPICS["side"], tg + o, f["side"])]
    return out


def passby_messages(runs: Sequence, detector_topics: dict[str, str]) -> list[Message]:
    """The messages of ``runs`` (``(encounter, frames, repetition)`` of :func:`hriml.sim.passby_replay.run_encounter`
    with ``keep_tracks``), encounter after encounter (module docstring). ``detector_topics``: ``{detector: topic}``."""
    missing = sorted({m.detector for enc, _, _ in runs for m in enc.msgs} - set(detector_topics))
    if missing:
        raise ValueError(f"record: no topic for detectors {missing} in the tracker config ({detector_topics})")
    out, clock = [], 0.0
    for e, (enc, frames, rep) in enumerate(runs):
        start = min([float(enc.grid[0])] + [float(m.t) for m in enc.msgs[:1]])
        o = clock - start
        out += _passby_encounter(e, enc, frames, rep, o, detector_topics)
        clock = float(enc.grid[-1]) + o + PASSBY_GAP_S
    return out


def _ros_name(name: str) -> str:
    """A predictor's name as one ROS name token (letters, digits, underscores; not starting with a digit)."""
    token = re.sub(r"[^A-Za-z0-9_]", "_", str(name))
    return token if token[:1].isalpha() else f"p_{token}"


def _sensed_messages(obs) -> list[Message]:
    """The rig's frames (stamped at capture, logged at arrival) and the true joints at the capture times."""
    out = [pose_array(TOPICS["sensed"], t, j, log_s=a) for t, a, j in zip(obs.capture_t, obs.arrival_t, obs.joints)]
    return out + [pose_array(TOPICS["truth"], t, j) for t, j in zip(obs.capture_t, obs.truth)]


def _truth_messages(record) -> list[Message]:
    """The repetition's meta message (at its first instant) and its whole true motion."""
    truth = record.trace["truth"]
    meta = {"scenario": record.scenario, "variant": truth.variant, "rep": int(truth.rep),
            "layout": record.trace["sensed"].layout, "info": {k: float(v) for k, v in truth.info.items()}}
    out = [string_message(TOPICS["meta"], float(truth.t[0]), json.dumps(meta))]
    return out + [pose_array(TOPICS["motion"], t, j) for t, j in zip(truth.t, truth.poses)]


def _stopped(scenario: str, t: np.ndarray, t_react: float) -> np.ndarray:
    """Per tick, whether the robot is stopped (see the module docstring)."""
    reacted = np.isfinite(t_react)
    if scenario.endswith("_exit"):
        return t < t_react if reacted else np.ones(len(t), dtype=bool)
    return t >= t_react if reacted else np.zeros(len(t), dtype=bool)


def _predictor_messages(record, end_effector) -> list[Message]:
    """One predictor's forecasts and the robot's commands, per control tick of its traced run."""
    tr, p = record.trace, _ros_name(record.predictor)
    t = tr["t"]
    out = [pose_array(TOPICS["prediction"].format(p=p), ti, x[None])
           for ti, x, ok in zip(t, tr["prediction"], tr["prediction_ok"]) if ok]
    ee = tr["ee"] if "ee" in tr else np.broadcast_to(np.asarray(end_effector, dtype=np.float64), (len(t), 3))
    out += [pose_stamped(TOPICS["ee_target"].format(p=p), ti, x) for ti, x in zip(t, ee)]
    if "t_react" in tr:
        topic = TOPICS["protective_stop"].format(p=p)
        out += [bool_message(topic, ti, s) for ti, s in zip(t, _stopped(record.scenario, t, tr["t_react"]))]
    return out


def replay_messages(records: list, end_effector=None) -> list[Message]:
    """The messages of the first traced repetition of ``records`` (:class:`~hriml.sim.scenarios.RunRecord` s of
    one ``Scenario.run``): its sensed and true joints once, each predictor's forecasts and commands.
    ``end_effector``: the robot's fixed end effector (the danger zone's), where a trace has no ``ee``."""
    traced = [r for r in records if r.trace is not None and "sensed" in r.trace]
    if not traced:
        raise ValueError("record: no traced repetition to write (the scenario kept no trace)")
    first = (traced[0].variant, traced[0].rep)
    runs = [r for r in traced if (r.variant, r.rep) == first]
    inputs = _sensed_messages(runs[0].trace["sensed"]) + _truth_messages(runs[0])
    return inputs + [m for r in runs for m in _predictor_messages(r, end_effector)]
