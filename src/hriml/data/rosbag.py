"""ROS recordings -> what hriml uses, without a ROS install: skeleton poses and people detections.

Reads a rosbag2 folder (``metadata.yaml`` beside ``.db3`` or ``.mcap`` files), a single ``.db3`` or ``.mcap``
file (an MCAP of the ``ros2`` profile, as ``ros2 bag record`` and :mod:`hriml.sim.record` write) or a ROS 1
``.bag``, through `rosbags <https://gitlab.com/ternaris/rosbags>`_ (its own CDR / ROS 1 deserialisation, message
definitions from the bag, else its standard ROS 2 types). A *topic map* says where each input is:

skeleton poses (:func:`read_skeleton`, :func:`read_motion`; ``data=rosbag``'s ``topics.poses``)
    ``geometry_msgs/msg/PoseArray``: one message per frame, one pose per joint in the order of ``joint_order``
    (default: the joints of the layout ``bag_layout``), positions in metres in the ``world`` frame (z up, REP
    103), a NaN position for a missing joint; the time of a frame is its ``header.stamp`` (``stamps="header"``,
    the capture time) or the bag's receive time (``stamps="log"``). rosbags' standard types hold no skeleton
    message (ROS4HRI's ``hri_msgs`` are not among them), so ``PoseArray`` is the skeleton format.
    :func:`read_motion` makes uniform-rate :class:`~hriml.data.sequence.MotionSequence` s of them exactly as
    the CSV loader does with timestamped rows (:mod:`hriml.data.csv_loader`): split at gaps longer than
    ``max_gap_s``, resampled linearly onto ``t0 + k / fps`` at the median rate, a frame NaN where a
    neighbouring sample misses the joint.
people detections (:func:`read_detections`; ``topics.detections``, default the detector topics of
    ``conf/people_tracker/default.yaml``, :func:`detector_topics`)
    per detector a ``geometry_msgs/msg/PoseArray`` (every detection of one message: the leg detector's
    ``/to_pose_array/leg_detector``, the upper-body detector's ``/upper_body_detector/bounding_box_centres``)
    or ``geometry_msgs/msg/PoseStamped`` (one detection per message) -> time-ordered
    :class:`~hriml.sensing.people_detectors.Detections` (x, y of each position; ``header.stamp``), the input of
    :meth:`hriml.perception.people_tracker.PeopleTracker.add_detections`.

Bad input is one :class:`BagError` (a ``ValueError``) naming the file, or a ``FileNotFoundError`` for a path
that does not exist: a mapped topic the bag lacks (the bag's topics are listed), a topic of another message
type than the map's (both named), a file that is not a readable bag (a truncated MCAP: "File end magic is
invalid"), a skeleton message with another number of poses than the joint order, repeated stamps.
"""

from __future__ import annotations

import os
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path

import numpy as np
from rosbags.highlevel import AnyReader, AnyReaderError
from rosbags.rosbag1 import ReaderError as Ros1ReaderError
from rosbags.rosbag2 import ReaderError as Ros2ReaderError
from rosbags.serde import SerdeError
from rosbags.typesys import Stores, get_typestore

from hriml.data.csv_loader import interpolate_uniform
from hriml.data.plausibility import (
    BONE_LENGTH_RANGE_M,
    DEFAULT_MAX_GAP_S,
    FRAME_RATE_RANGE_HZ,
    check_output_frames,
    in_range,
    median_bone_length,
)
from hriml.data.sequence import MotionSequence
from hriml.sensing.people_detectors import Detections, merge_streams
from hriml.skeleton import get_layout

__all__ = ["BagError", "POSE_ARRAY", "POSE_STAMPED", "STRING", "open_bag", "read_pose_arrays", "read_planar_poses",
           "read_strings",
           "read_skeleton", "read_motion", "bag_sequences", "read_detections", "detector_topics"]

POSE_ARRAY = "geometry_msgs/msg/PoseArray"
POSE_STAMPED = "geometry_msgs/msg/PoseStamped"
STRING = "std_msgs/msg/String"
STAMPS = ("header", "log")
BAG_SUFFIXES = (".db3", ".mcap", ".bag")
_READ_ERRORS = (AnyReaderError, Ros1ReaderError, Ros2ReaderError, SerdeError, AssertionError, EOFError, OSError)


class BagError(ValueError):
    """A recording that cannot give what the topic map asks for; the message names the file and says why."""


def _bag_path(path: str | os.PathLike) -> Path:
    """``path`` as a ``Path``, or ``FileNotFoundError`` / :class:`BagError` when it cannot be a bag."""
    p = Path(str(path)).expanduser()
    if not p.exists():
        raise FileNotFoundError(f"rosbag: {p} does not exist (expected a rosbag2 folder, a .db3 or .mcap file, "
                                "or a ROS 1 .bag)")
    if p.is_dir() and not (p / "metadata.yaml").is_file():
        raise BagError(f"rosbag: folder {p} has no metadata.yaml, so it is not a rosbag2 folder (give the bag's "
                       "folder or one of its .db3 / .mcap files)")
    if p.is_file() and p.suffix.lower() not in BAG_SUFFIXES:
        raise BagError(f"rosbag: {p}: expected a rosbag2 folder or a file ending in {', '.join(BAG_SUFFIXES)}")
    return p


@contextmanager
def open_bag(path: str | os.PathLike) -> Iterator[AnyReader]:
    """An open rosbags ``AnyReader`` of one recording (see the module docstring for what it reads)."""
    p = _bag_path(path)
    reader = AnyReader([p], default_typestore=get_typestore(Stores.LATEST))
    try:
        reader.open()
    except _READ_ERRORS as e:
        mcap = p.suffix.lower() == ".mcap" or (p.is_dir() and any(p.glob("*.mcap")))
        hint = " (an MCAP cut short by a crash can be repaired with `mcap recover`)" if mcap else ""
        raise BagError(f"rosbag: {p} is not a readable bag ({e}): a truncated or corrupt file?{hint}") from None
    try:
        yield reader
    finally:
        reader.close()


def _topic_list(reader: AnyReader) -> str:
    return ", ".join(f"{c.topic} ({c.msgtype})" for c in sorted(reader.connections, key=lambda c: c.topic)) or "none"


def _connections(reader: AnyReader, topic: str, types: Sequence[str], key: str, where: Path) -> list:
    """The bag's connections of ``topic``; a :class:`BagError` when it has none or another type than ``types``."""
    conns = [c for c in reader.connections if c.topic == topic]
    if not conns:
        raise BagError(f"rosbag: {where} has no topic {topic!r} ({key}); its topics: {_topic_list(reader)}")
    wrong = sorted({c.msgtype for c in conns} - set(types))
    if wrong:
        raise BagError(f"rosbag: {where}: topic {topic} holds {wrong[0]} messages but the topic map ({key}) "
                       f"expects {' or '.join(types)}")
    return conns


def _messages(reader: AnyReader, conns: list, where: Path) -> Iterator[tuple[int, object]]:
    """``(receive time ns, message)`` of ``conns`` in receive order; a corrupt record is a :class:`BagError`."""
    try:
        for c, t_log, raw in reader.messages(connections=conns):
            yield t_log, reader.deserialize(raw, c.msgtype)
    except _READ_ERRORS as e:
        raise BagError(f"rosbag: {where}: reading {conns[0].topic}: {e} (a truncated or corrupt file?)") from None


def _stamp_ns(msg, t_log: int, stamps: str) -> int:
    if stamps == "log":
        return int(t_log)
    return int(msg.header.stamp.sec) * 1_000_000_000 + int(msg.header.stamp.nanosec)


def _positions(msg) -> np.ndarray:
    """``(K, 3)`` float64 positions of a PoseArray's poses or a PoseStamped's pose."""
    poses = msg.poses if hasattr(msg, "poses") else [msg.pose]
    return np.array([(q.position.x, q.position.y, q.position.z) for q in poses], dtype=np.float64).reshape(-1, 3)


def _check_stamps(stamps: str) -> None:
    if stamps not in STAMPS:
        raise ValueError(f"rosbag: stamps={stamps!r}: expected 'header' (the messages' header stamps) or 'log' "
                         "(the bag's receive times)")


def read_pose_arrays(path: str | os.PathLike, topic: str, stamps: str = "header", key: str = "topic",
                     types: Sequence[str] = (POSE_ARRAY,)) -> tuple[np.ndarray, list[np.ndarray]]:
    """Every message of ``topic`` as ``(times ns (N,) int64, [positions (K_i, 3) float64, ...])`` in receive order.

    ``key`` names the topic map entry in errors; ``types`` are the message types accepted.
    """
    _check_stamps(stamps)
    with open_bag(path) as reader:
        where = Path(str(path))
        conns = _connections(reader, topic, types, key, where)
        t, pos = [], []
        for t_log, msg in _messages(reader, conns, where):
            t.append(_stamp_ns(msg, t_log, stamps))
            pos.append(_positions(msg))
    return np.asarray(t, dtype=np.int64), pos


def read_planar_poses(path: str | os.PathLike, topic: str, key: str = "topic") -> tuple[np.ndarray, np.ndarray]:
    """A robot's pose topic (``PoseStamped``, or a ``PoseArray``'s first pose) as ``(stamps ns (N,), (N, 3) x, y,
    yaw)``: the yaw about z of each orientation quaternion, in receive order."""
    with open_bag(path) as reader:
        where = Path(str(path))
        conns = _connections(reader, topic, (POSE_STAMPED, POSE_ARRAY), key, where)
        t, out = [], []
        for t_log, msg in _messages(reader, conns, where):
            pose = msg.pose if hasattr(msg, "pose") else msg.poses[0]
            q = pose.orientation
            t.append(_stamp_ns(msg, t_log, "header"))
            out.append((pose.position.x, pose.position.y,
                        np.arctan2(2 * (q.w * q.z + q.x * q.y), 1 - 2 * (q.y * q.y + q.z * q.z))))
    return np.asarray(t, dtype=np.int64), np.asarray(out, dtype=np.float64).reshape(-1, 3)


def read_strings(path: str | os.PathLike, topic: str, key: str = "topic") -> list[tuple[int, str]]:
    """Every ``std_msgs/msg/String`` of ``topic`` as ``(receive time ns, text)``, in receive order."""
    with open_bag(path) as reader:
        where = Path(str(path))
        conns = _connections(reader, topic, (STRING,), key, where)
        return [(int(t_log), str(msg.data)) for t_log, msg in _messages(reader, conns, where)]


def _joint_slots(layout: str, joint_order: Sequence[str] | None) -> tuple[str, list[int]]:
    """The layout's name and, per pose of a message, the index of its joint in the layout."""
    lay = get_layout(layout)
    order = list(joint_order) if joint_order else list(lay.joints)
    unknown = [j for j in order if j not in lay.joints]
    if unknown or len(set(order)) != len(order):
        raise ValueError(f"rosbag: joint_order {order}: expected distinct joints of layout {lay.name} "
                         f"{list(lay.joints)}" + (f"; unknown {unknown}" if unknown else ""))
    return lay.name, [lay.index(j) for j in order]


def read_skeleton(path: str | os.PathLike, topic: str, layout: str = "UPPER8",
                  joint_order: Sequence[str] | None = None, stamps: str = "header",
                  key: str = "topics.poses") -> tuple[np.ndarray, np.ndarray]:
    """A skeleton topic as ``(times s (N,) increasing, poses (N, J, 3) float64 metres in ``layout``)``; a joint
    of the layout that ``joint_order`` leaves out, or a NaN position, is NaN."""
    name, slots = _joint_slots(layout, joint_order)
    t_ns, pos = read_pose_arrays(path, topic, stamps, key)
    bad = next((i for i, p in enumerate(pos) if len(p) != len(slots)), None)
    if bad is not None:
        raise BagError(f"rosbag: {path}: message {bad} of {topic} has {len(pos[bad])} poses, the joint order "
                       f"({key}, layout {name}) has {len(slots)}")
    if not pos:
        raise BagError(f"rosbag: {path}: topic {topic} ({key}) has no messages")
    order = np.argsort(t_ns, kind="stable")
    t_ns = t_ns[order]
    if (np.diff(t_ns) <= 0).any():
        i = int(np.flatnonzero(np.diff(t_ns) <= 0)[0])
        raise BagError(f"rosbag: {path}: two messages of {topic} are stamped {t_ns[i] * 1e-9:.9f} s (stamps={stamps})")
    poses = np.full((len(t_ns), get_layout(name).n_joints, 3), np.nan)
    poses[:, slots] = np.stack(pos)[order]
    poses[~np.isfinite(poses).all(axis=-1)] = np.nan
    return t_ns * 1e-9, poses


def _check_units(t: np.ndarray, poses: np.ndarray, layout: str, where: str) -> None:
    """Refuse a median sample rate outside 1-1000 Hz or a median bone outside 0.04-1 m (not metres)."""
    rate = 1.0 / float(np.median(np.diff(t))) if len(t) > 1 else None
    if rate is not None and not in_range(rate, FRAME_RATE_RANGE_HZ):
        raise BagError(f"{where}: the median step between stamps is {1 / rate:.4g} s ({rate:.4g} Hz), outside "
                       f"{FRAME_RATE_RANGE_HZ[0]:g}-{FRAME_RATE_RANGE_HZ[1]:g} Hz: are the header stamps set? "
                       "(stamps=log uses the receive times; check_units=false loads it as it is)")
    bone = median_bone_length(poses, layout)
    if bone is not None and not in_range(bone, BONE_LENGTH_RANGE_M):
        raise BagError(f"{where}: the median bone of layout {layout} is {bone:.4g} m, outside "
                       f"{BONE_LENGTH_RANGE_M[0]:g}-{BONE_LENGTH_RANGE_M[1]:g} m: positions must be metres (REP 103) "
                       "in the joint order of the map (bag_layout, joint_order); check_units=false loads it as it is")


def _median_fps(t: np.ndarray, where: str) -> float:
    """The median sample rate, rounded to an integer within 1e-6 (as the CSV loader)."""
    if len(t) < 2:
        raise BagError(f"{where}: one message gives no frame rate")
    fps = 1.0 / float(np.median(np.diff(t)))
    return float(round(fps)) if round(fps) > 0 and abs(round(fps) - fps) < 1e-6 * fps else fps


def _segments(t: np.ndarray, max_gap_s: float | None) -> list[tuple[int, int]]:
    cuts = [] if max_gap_s is None else (np.flatnonzero(np.diff(t) > max_gap_s) + 1).tolist()
    bounds = [0, *cuts, len(t)]
    return list(zip(bounds[:-1], bounds[1:]))


def _uniform(t: np.ndarray, poses: np.ndarray, fps: float, where: str) -> tuple[np.ndarray, bool]:
    """``poses`` on the grid ``t[0] + k / fps`` spanning ``t``, and whether they were resampled."""
    n = check_output_frames(np.floor((t[-1] - t[0]) * fps + 1e-6) + 1, len(t),
                            f"{where}: resampling {t[-1] - t[0]:.4g} s at {fps:g} FPS", "check the stamps")
    t_out = t[0] + np.arange(n) / fps
    if len(t) == n and np.allclose(t, t_out, rtol=0, atol=1e-6 / fps):
        return poses, False
    return interpolate_uniform(t, poses, t_out), True


def read_motion(path: str | os.PathLike, topic: str, layout: str = "UPPER8",
                joint_order: Sequence[str] | None = None, stamps: str = "header",
                max_gap_s: float | None = DEFAULT_MAX_GAP_S, check_units: bool = True,
                key: str = "topics.poses") -> list[MotionSequence]:
    """A skeleton topic as uniform-rate sequences (metres, ``layout``), one per stretch between gaps longer than
    ``max_gap_s``; segment ``k`` starts at its first stamp, ``meta["t0"]`` (s), frame ``i`` at ``t0 + i / fps``."""
    where = f"{path} {topic}"
    t, poses = read_skeleton(path, topic, layout, joint_order, stamps, key)
    name = get_layout(layout).name
    if check_units:
        _check_units(t, poses, name, where)
    fps = _median_fps(t, where)
    segs = _segments(t, max_gap_s)
    out = []
    for k, (a, b) in enumerate(segs):
        p, resampled = _uniform(t[a:b], poses[a:b], fps, where)
        meta = {"format": "rosbag", "topic": topic, "t0": float(t[a]), "n_samples": b - a, "resampled": resampled,
                "segment": k, "n_segments": len(segs)}
        out.append(MotionSequence(poses=p.astype(np.float32), fps=fps, layout=name, source=str(path),
                                  subject=Path(str(path)).stem, meta=meta))
    return out


def bag_sequences(cfg: dict) -> list[MotionSequence]:
    """``data.source=rosbag``: the sequences of the bag ``cfg["path"]`` (or of each of ``cfg["paths"]``) on the
    topic ``cfg["topics"]["poses"]`` in ``bag_layout`` / ``joint_order`` (see ``conf/data/rosbag.yaml``)."""
    bags = [cfg["path"]] if cfg.get("path") else list(cfg.get("paths") or [])
    topic = (cfg.get("topics") or {}).get("poses")
    if not bags:
        raise ValueError("data.path is empty: give a rosbag2 folder, a .db3 or .mcap file, or a ROS 1 .bag")
    if not topic:
        raise ValueError("data.topics.poses is empty: name the skeleton topic (geometry_msgs/msg/PoseArray)")
    return [s for bag in bags for s in read_motion(
        bag, topic, cfg.get("bag_layout") or "UPPER8", cfg.get("joint_order"), cfg.get("stamps", "header"),
        cfg.get("max_gap_s", DEFAULT_MAX_GAP_S), bool(cfg.get("check_units", True)))]


def detector_topics(tracker_cfg: dict) -> dict[str, str]:
    """``{detector: topic}`` of a people tracker config in the seed's keys (``bayes_people_tracker.detectors.
    <name>.topic``, as ``conf/people_tracker/default.yaml``; with or without the top-level key)."""
    dets = (tracker_cfg.get("bayes_people_tracker", tracker_cfg) or {}).get("detectors") or {}
    missing = [n for n, d in dets.items() if not (d or {}).get("topic")]
    if not dets or missing:
        raise ValueError(f"detector_topics: every detector needs a topic; got detectors {list(dets)}"
                         + (f", no topic for {missing}" if missing else ""))
    return {n: str(d["topic"]) for n, d in dets.items()}


def read_detections(path: str | os.PathLike, topics: dict[str, str], stamps: str = "header") -> list[Detections]:
    """Every detector's messages (``topics``: ``{detector: topic}``) as time-ordered ``Detections`` of (x, y)
    positions (``source`` -1: a recording knows no ground truth), ready for ``PeopleTracker.add_detections``."""
    msgs: list[Detections] = []
    for name, topic in topics.items():
        t_ns, pos = read_pose_arrays(path, topic, stamps, f"topics.detections.{name}", (POSE_ARRAY, POSE_STAMPED))
        msgs += [Detections(t=float(t * 1e-9), detector=name, positions=p[:, :2].copy(),
                            source=np.full(len(p), -1, dtype=np.int64)) for t, p in zip(t_ns, pos)]
    return merge_streams(msgs)
