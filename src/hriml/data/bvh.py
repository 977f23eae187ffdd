"""BVH motion capture files -> :class:`~hriml.data.sequence.MotionSequence` in the ``world`` frame.

``load_bvh(path)`` parses the file, runs forward kinematics (FK) over all frames at once, picks the
joints of a hriml layout through a :mod:`~hriml.data.joint_maps` map, converts to metres and rotates into
the ``world`` frame. ``bvh_info(path)`` reads only the header.

Conventions (the ones the BVH format leaves open are stated here):
- A joint's local rotation is the product of its rotation channels *in the order the file lists them*:
  ``CHANNELS 3 Zrotation Yrotation Xrotation`` means ``R = Rz(z) @ Ry(y) @ Rx(x)`` (intrinsic
  rotations, angles in degrees). World rotation ``R_j = R_parent @ R_local``, world position
  ``p_j = p_parent + R_parent @ t_j`` with ``t_j`` the joint's ``OFFSET``.
- Position channels on a non-root joint replace the matching ``OFFSET`` components (Perception Neuron
  "with displacement" exports carry them on every joint). On the root they either replace the
  ``OFFSET`` (``root_offset="replace"``, as pybvh and bvhio read them) or
  are added to it (``"add"``, the CC_Base files); each joint map carries its default.
- ``world`` frame: metres, z up. BVH is y up, so ``(x, y, z)_bvh -> (x, -z, y)_world``: the proper
  rotation :data:`BVH_TO_WORLD` (+90 degrees about x, determinant +1, so left stays left).
- A ``Frame Time`` within 0.01 % of ``1/N`` (files store ``0.0083333``) gives ``fps = N`` exactly;
  ``load_bvh`` refuses one outside 1-1000 FPS (``hriml.data.plausibility``), and a resampling to more than
  100 frames per file frame, before allocating it.
- A ``nan``/``inf`` channel value makes the joints it moves missing (NaN, confidence 0) in that frame;
  ``load_bvh`` logs one warning with the count and the first frame and channel.

Why not a library: of the two installed BVH parsers, pybvh 0.9.0 is vectorised (0.04 s for the 2752
frames of ``cmu_01_01``, as fast as this module) and agrees with this module's FK to 1e-9 of a unit on
the shipped files (``tests/test_bvh.py`` checks it), but it refuses position channels on non-root joints
(Perception Neuron "with displacement" exports, which INHARD's per-joint positions suggest) and drops the
root ``OFFSET`` (wrong for the CC_Base files); bvhio 1.5.4 takes 2.2 s to parse ``cmu_01_01`` plus a
Python loop per frame for FK (0.4 s more), and loops forever on a truncated MOTION block. The FK here
is ~50 lines of NumPy, vectorised over frames, and visits only the joints a map needs.
"""

from __future__ import annotations

import itertools
import logging
import numbers
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from hriml.data.joint_maps import (
    ROOT_OFFSET_MODES,
    JointMap,
    check_scale,
    detect_joint_map,
    get_joint_map,
    make_joint_map,
)
from hriml.data.plausibility import (
    ARM_LENGTH_RANGE_M,  # noqa: F401 (re-exported for older imports)
    FRAME_RATE_RANGE_HZ,
    check_arm_length,
    in_range,
)
from hriml.data.sequence import MotionSequence, resample
from hriml.skeleton import get_layout

log = logging.getLogger(__name__)

__all__ = [
    "BVH_TO_WORLD",
    "BvhJoint",
    "BvhFile",
    "BvhInfo",
    "read_bvh",
    "bvh_info",
    "forward_kinematics",
    "bvh_to_world",
    "load_bvh",
]

#: Rotation taking BVH's y-up axes to hriml's z-up ``world`` axes: ``(x, y, z) -> (x, -z, y)``.
BVH_TO_WORLD = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])

_CHANNELS = {
    f"{a}{k}".lower(): (k, a.upper()) for a in "xyz" for k in ("position", "rotation")
}


@dataclass(frozen=True)
class BvhJoint:
    """One joint of a BVH hierarchy. ``channels`` are the file's names (``Zrotation``, ...) in file order;
    ``column`` is the index of the first of them in a motion line; ``parent`` is -1 for the root."""

    name: str
    parent: int
    offset: tuple[float, float, float]
    channels: tuple[str, ...]
    column: int


@dataclass(frozen=True)
class BvhInfo:
    """What the header of a BVH file says."""

    path: str
    fps: float
    frame_time: float
    n_frames: int
    joints: tuple[str, ...]
    n_channels: int

    @property
    def duration(self) -> float:
        """Seconds from the first to the last frame."""
        return max(self.n_frames - 1, 0) / self.fps


@dataclass(frozen=True)
class BvhFile:
    """A parsed BVH file: the hierarchy and the raw motion table ``(n_frames, n_channels)`` (degrees and
    file units, as written)."""

    info: BvhInfo
    joints: tuple[BvhJoint, ...]
    motion: np.ndarray

    @property
    def joint_names(self) -> tuple[str, ...]:
        return self.info.joints

    @property
    def fps(self) -> float:
        return self.info.fps

    def index(self, name: str) -> int:
        try:
            return self.info.joints.index(name)
        except ValueError:
            raise KeyError(f"{self.info.path}: no joint {name!r}; joints are {list(self.info.joints)}") from None


# --------------------------------------------------------------------------------------------------
# Parsing
# --------------------------------------------------------------------------------------------------


class _Tokens:
    """Whitespace tokens of a BVH header with their line numbers, read lazily line by line."""

    def __init__(self, f, path: str) -> None:
        self._f = f
        self.path = path
        self.line = 0
        self._buf: list[str] = []

    def _fill(self) -> bool:
        while not self._buf:
            raw = self._f.readline()
            if raw == "":
                return False
            self.line += 1
            if self.line == 1:
                raw = raw.lstrip("\ufeff")
            self._buf = raw.split()
        return True

    def next(self, expected: str) -> str:
        if not self._fill():
            raise ValueError(
                f"{self.path}: truncated BVH header: the file ends at line {self.line} where {expected} was expected"
            )
        return self._buf.pop(0)

    def expect(self, word: str, context: str) -> None:
        tok = self.next(f"{word!r} ({context})")
        if tok != word:
            raise ValueError(f"{self.path}, line {self.line}: expected {word!r} ({context}), found {tok!r}")

    def number(self, kind: type, what: str) -> float | int:
        tok = self.next(what)
        try:
            return kind(tok)
        except ValueError:
            raise ValueError(f"{self.path}, line {self.line}: expected {what}, found {tok!r}") from None


def _parse_header(tok: _Tokens) -> tuple[list[BvhJoint], int, float]:
    path = tok.path
    first = tok.next("'HIERARCHY'") if tok._fill() else None
    if first != "HIERARCHY":
        found = "an empty file" if first is None else repr(first[:40])
        raise ValueError(f"{path}: not a BVH file: expected 'HIERARCHY' at the start, found {found}")

    joints: list[dict] = []
    stack: list[int | None] = []  # open blocks: joint index, or None for an End Site
    column = 0
    while True:
        t = tok.next("a joint, '}' or 'MOTION'")
        if t in ("ROOT", "JOINT"):
            name = tok.next(f"the name of a {t}")
            if t == "ROOT" and (stack or joints):
                raise ValueError(
                    f"{path}, line {tok.line}: a second ROOT {name!r}; only one skeleton per file is supported"
                )
            if t == "JOINT" and not stack:
                raise ValueError(f"{path}, line {tok.line}: JOINT {name!r} outside the ROOT block")
            if t == "JOINT" and stack[-1] is None:
                raise ValueError(f"{path}, line {tok.line}: JOINT {name!r} inside an End Site block")
            if any(j["name"] == name for j in joints):
                raise ValueError(f"{path}, line {tok.line}: duplicate joint name {name!r}")
            tok.expect("{", f"opening the block of {name}")
            joints.append(
                {"name": name, "parent": stack[-1] if stack else -1, "offset": None, "channels": None, "line": tok.line}
            )
            stack.append(len(joints) - 1)
        elif t == "End":
            tok.expect("Site", "'End Site'")
            tok.expect("{", "opening an End Site block")
            if not stack:
                raise ValueError(f"{path}, line {tok.line}: End Site outside the ROOT block")
            stack.append(None)
        elif t == "OFFSET":
            if not stack:
                raise ValueError(f"{path}, line {tok.line}: OFFSET outside any joint block")
            off = tuple(float(tok.number(float, "an OFFSET value")) for _ in range(3))
            if stack[-1] is not None:
                joints[stack[-1]]["offset"] = off
        elif t == "CHANNELS":
            if not stack or stack[-1] is None:
                raise ValueError(f"{path}, line {tok.line}: CHANNELS outside a joint block")
            n = int(tok.number(int, "the channel count after CHANNELS"))
            if n < 0:
                raise ValueError(f"{path}, line {tok.line}: negative channel count {n}")
            names = [tok.next("a channel name") for _ in range(n)]
            bad = [c for c in names if c.lower() not in _CHANNELS]
            if bad:
                raise ValueError(
                    f"{path}, line {tok.line}: unknown channel(s) {bad} for joint {joints[stack[-1]]['name']!r}; "
                    "expected Xposition/Yposition/Zposition/Xrotation/Yrotation/Zrotation"
                )
            joints[stack[-1]]["channels"] = tuple(names)
            joints[stack[-1]]["column"] = column
            column += n
        elif t == "}":
            if not stack:
                raise ValueError(f"{path}, line {tok.line}: unmatched '}}'")
            stack.pop()
        elif t == "MOTION":
            if stack:
                raise ValueError(f"{path}, line {tok.line}: MOTION before the hierarchy's blocks are closed")
            break
        else:
            raise ValueError(f"{path}, line {tok.line}: unexpected {t!r} in the HIERARCHY section")

    if not joints:
        raise ValueError(f"{path}: the HIERARCHY section declares no ROOT joint")
    for j in joints:
        for key in ("offset", "channels"):
            if j[key] is None:
                raise ValueError(f"{path}: joint {j['name']!r} (line {j['line']}) has no {key.upper()} line")

    tok.expect("Frames:", "after MOTION")
    n_frames = int(tok.number(int, "the frame count after 'Frames:'"))
    if n_frames < 1:
        raise ValueError(f"{path}, line {tok.line}: 'Frames: {n_frames}': expected at least one frame")
    tok.expect("Frame", "the 'Frame Time:' line")
    tok.expect("Time:", "the 'Frame Time:' line")
    frame_time = float(tok.number(float, "the frame time in seconds after 'Frame Time:'"))
    if not (0 < frame_time < float("inf")):
        raise ValueError(f"{path}, line {tok.line}: 'Frame Time: {frame_time}': expected a positive number of seconds")
    if tok._buf:
        raise ValueError(f"{path}, line {tok.line}: unexpected {tok._buf[0]!r} after the frame time")
    out = [BvhJoint(j["name"], j["parent"], j["offset"], j["channels"], j["column"]) for j in joints]
    return out, n_frames, frame_time


def _fps_from_frame_time(frame_time: float) -> float:
    fps = 1.0 / frame_time
    rounded = round(fps)
    if rounded > 0 and abs(rounded - fps) / fps < 1e-4:
        return float(rounded)
    return fps


def _open(path: str | os.PathLike) -> tuple[Path, object]:
    p = Path(path)
    if not p.is_file():
        raise FileNotFoundError(f"BVH file not found: {str(p)!r}" + (" (it is a directory)" if p.is_dir() else ""))
    return p, open(p, encoding="utf-8", errors="replace", newline=None)


def _read(path: str | os.PathLike, motion: bool) -> BvhFile:
    p, f = _open(path)
    with f:
        tok = _Tokens(f, str(p))
        joints, n_frames, frame_time = _parse_header(tok)
        n_channels = sum(len(j.channels) for j in joints)
        info = BvhInfo(str(p), _fps_from_frame_time(frame_time), frame_time, n_frames,
                       tuple(j.name for j in joints), n_channels)
        if not motion:
            return BvhFile(info, tuple(joints), np.empty((0, n_channels)))
        first_line = tok.line + 1
        rest = f.read()
    lines = [(first_line + i, ln) for i, ln in enumerate(rest.splitlines()) if ln.strip()]
    if len(lines) != n_frames:
        what = "is truncated" if len(lines) < n_frames else "has extra lines"
        raise ValueError(
            f"{p}: MOTION block {what}: 'Frames: {n_frames}' declared but {len(lines)} frame lines found"
        )
    rows = [ln.split() for _, ln in lines]
    for k, row in enumerate(rows):
        if len(row) != n_channels:
            raise ValueError(
                f"{p}, line {lines[k][0]} (frame {k}): {len(row)} values, expected {n_channels} "
                f"(the channels of {len(joints)} joints); the MOTION block is truncated or malformed"
            )
    try:
        data = np.array(list(itertools.chain.from_iterable(rows)), dtype=np.float64)
    except ValueError:
        for k, row in enumerate(rows):
            for c, v in enumerate(row):
                try:
                    float(v)
                except ValueError:
                    raise ValueError(
                        f"{p}, line {lines[k][0]} (frame {k}, value {c}): {v!r} is not a number"
                    ) from None
        raise
    return BvhFile(info, tuple(joints), data.reshape(n_frames, n_channels))


def read_bvh(path: str | os.PathLike) -> BvhFile:
    """Parse a BVH file (hierarchy and motion, as written). Errors name the file and line."""
    return _read(path, motion=True)


def bvh_info(path: str | os.PathLike) -> BvhInfo:
    """Frame rate, frame count, joint names (and frame time, channel count) from the header alone."""
    return _read(path, motion=False).info


# --------------------------------------------------------------------------------------------------
# Forward kinematics
# --------------------------------------------------------------------------------------------------


def _axis_rotations(axis: str, degrees: np.ndarray) -> np.ndarray:
    """``(T, 3, 3)`` rotations by ``degrees`` about ``axis`` ('X', 'Y' or 'Z'), right-handed."""
    a = np.deg2rad(degrees)
    c, s = np.cos(a), np.sin(a)
    R = np.zeros(a.shape + (3, 3))
    i = "XYZ".index(axis)
    j, k = (i + 1) % 3, (i + 2) % 3
    R[..., i, i] = 1.0
    R[..., j, j] = c
    R[..., j, k] = -s
    R[..., k, j] = s
    R[..., k, k] = c
    return R


def forward_kinematics(
    bvh: BvhFile, joints: Sequence[str] | None = None, root_offset: str = "replace"
) -> np.ndarray:
    """World positions ``(T, len(joints), 3)`` (float64) of ``joints`` (default: all, in file order), in the
    file's own units and axes (BVH y up). Only the requested joints and their ancestors are computed.
    ``root_offset``: see :data:`hriml.data.joint_maps.ROOT_OFFSET_MODES`."""
    if root_offset not in ROOT_OFFSET_MODES:
        raise ValueError(f"root_offset must be one of {ROOT_OFFSET_MODES}, got {root_offset!r}")
    names = list(bvh.joint_names) if joints is None else list(joints)
    wanted = [bvh.index(n) for n in names]
    needed: set[int] = set()
    for i in wanted:
        while i >= 0 and i not in needed:
            needed.add(i)
            i = bvh.joints[i].parent
    T = bvh.motion.shape[0]
    pos: dict[int, np.ndarray] = {}
    rot: dict[int, np.ndarray] = {}
    for i in sorted(needed):  # file order: a parent comes before its children
        jt = bvh.joints[i]
        t = np.broadcast_to(np.asarray(jt.offset, dtype=np.float64), (T, 3)).copy()
        R = None
        for c, ch in enumerate(jt.channels):
            kind, axis = _CHANNELS[ch.lower()]
            values = bvh.motion[:, jt.column + c]
            if kind == "position":
                ax = "XYZ".index(axis)
                t[:, ax] = t[:, ax] + values if (jt.parent < 0 and root_offset == "add") else values
            else:
                Ra = _axis_rotations(axis, values)
                R = Ra if R is None else R @ Ra
        if jt.parent < 0:
            pos[i] = t
            rot[i] = R if R is not None else np.broadcast_to(np.eye(3), (T, 3, 3))
        else:
            Rp = rot[jt.parent]
            pos[i] = pos[jt.parent] + np.einsum("tij,tj->ti", Rp, t)
            rot[i] = Rp if R is None else Rp @ R
    if not wanted:
        return np.zeros((T, 0, 3))
    return np.stack([pos[i] for i in wanted], axis=1)


def bvh_to_world(points: np.ndarray) -> np.ndarray:
    """Rotate points ``(..., 3)`` from BVH's y-up axes to the z-up ``world`` axes: ``(x, y, z) -> (x, -z, y)``."""
    return np.asarray(points) @ BVH_TO_WORLD.T


# --------------------------------------------------------------------------------------------------
# Loader
# --------------------------------------------------------------------------------------------------


def _is_real(x: object) -> bool:
    return isinstance(x, numbers.Real) and not isinstance(x, bool)


def _resolve_map(joint_map: str | Mapping | JointMap, bvh: BvhFile, scale: float | None) -> JointMap:
    path = bvh.info.path
    if isinstance(joint_map, JointMap):
        return joint_map
    if isinstance(joint_map, Mapping):
        if scale is None:
            raise ValueError(
                f"load_bvh({path!r}): a joint map given as a dict needs scale= (metres per file unit: "
                "0.01 for cm, 0.0254 for inches, 1.0 for metres)"
            )
        try:
            return make_joint_map(joint_map, scale)
        except ValueError as e:
            raise ValueError(f"load_bvh({path!r}): {e}") from None
    if isinstance(joint_map, str) and joint_map.lower() == "auto":
        return detect_joint_map(bvh.joint_names, what=path)
    try:
        return get_joint_map(joint_map)
    except ValueError as e:
        raise ValueError(f"load_bvh({path!r}): {e}") from None


def _channel_name(bvh: BvhFile, column: int) -> str:
    """``"joint channel"`` of motion column ``column``."""
    for jt in bvh.joints:
        if jt.column <= column < jt.column + len(jt.channels):
            return f"{jt.name} {jt.channels[column - jt.column]}"
    return f"column {column}"


def _non_finite_as_missing(bvh: BvhFile) -> tuple[BvhFile, int, str]:
    """``bvh`` with its nan/inf channel values set to NaN (so FK makes the joints they move NaN), the number
    of frames that held one, and where the first is (frame and channel)."""
    bad = ~np.isfinite(bvh.motion)
    if not bad.any():
        return bvh, 0, ""
    frame, column = (int(i) for i in np.argwhere(bad)[0])
    first = f"frame {frame}, channel {_channel_name(bvh, column)!r} = {float(bvh.motion[frame, column])!r}"
    return replace(bvh, motion=np.where(bad, np.nan, bvh.motion)), int(bad.any(axis=1).sum()), first


def _check_frame_rate(bvh: BvhFile) -> None:
    lo, hi = FRAME_RATE_RANGE_HZ
    if not in_range(bvh.fps, FRAME_RATE_RANGE_HZ):
        raise ValueError(
            f"{bvh.info.path}: 'Frame Time: {bvh.info.frame_time:g}' gives {bvh.fps:.3g} FPS, outside the "
            f"{lo:g}-{hi:g} FPS of a motion recording: the header is wrong (Frame Time is seconds per frame; "
            "check_units=False loads it anyway)"
        )


def load_bvh(
    path: str | os.PathLike,
    joint_map: str | Mapping | JointMap = "auto",
    layout: str = "UPPER8",
    scale: float | None = None,
    fps: float | None = None,
    *,
    root_offset: str | None = None,
    check_units: bool = True,
) -> MotionSequence:
    """Load a BVH file as a :class:`MotionSequence` in ``layout``, metres, ``world`` frame (z up).

    ``joint_map``: ``"auto"`` (detected from the joint names), a built-in name (``cmu``, ``cc_base``,
    ``pymo``, ``inhard``), a :class:`~hriml.data.joint_maps.JointMap`, or a dict
    ``{hriml joint: BVH joint | [BVH joints to average] | None}`` (then ``scale`` is required).
    ``scale``: metres per file unit, overriding the map's default. ``fps``: resample to this rate
    (:func:`hriml.data.sequence.resample`); ``None`` keeps the file's rate. ``root_offset``: override the
    map's root convention (``"replace"`` or ``"add"``). ``check_units``: refuse a result whose arms
    (shoulder-elbow-wrist) are not 0.25-1.2 m long, which catches a wrong unit scale, and a ``Frame Time``
    giving a rate outside 1-1000 FPS (:mod:`hriml.data.plausibility`).

    A ``nan``/``inf`` channel value makes the joints that channel moves missing (NaN, confidence 0) in
    its frame, and logs one warning naming the file, the number of such frames and the first (frame and
    channel); ``meta["non_finite_frames"]`` keeps the count.

    Raises ``FileNotFoundError`` for a missing file and ``ValueError`` naming the file for: not a BVH or a
    truncated header, a MOTION block with fewer/more frames or values than declared, a joint the map
    needs that the file lacks, a bad unit scale or frame rate, an unknown layout or map, a resampling to
    ``fps`` of more than 100 frames per file frame.
    """
    if scale is not None:
        scale = check_scale(scale, f"load_bvh({str(path)!r})")
    if fps is not None and not (_is_real(fps) and 0 < float(fps) < float("inf")):
        raise ValueError(f"load_bvh({str(path)!r}): fps must be a positive number, got {fps!r}")
    try:
        lay = get_layout(layout)
    except KeyError as e:
        raise ValueError(f"load_bvh({str(path)!r}): {e.args[0]}") from None

    bvh = read_bvh(path)
    where = bvh.info.path
    if check_units:
        _check_frame_rate(bvh)
    bvh, n_bad, first_bad = _non_finite_as_missing(bvh)
    jm = _resolve_map(joint_map, bvh, scale)
    scale_m = jm.scale if scale is None else scale
    mode = jm.root_offset if root_offset is None else root_offset
    if mode not in ROOT_OFFSET_MODES:
        raise ValueError(f"load_bvh({where!r}): root_offset must be one of {ROOT_OFFSET_MODES}, got {mode!r}")

    try:
        sources = {j: jm.sources(j) for j in lay.joints}
    except ValueError as e:
        raise ValueError(f"{where}: {e}") from None
    needed = jm.required_bvh_joints(lay)
    missing = [n for n in needed if n not in bvh.joint_names]
    if missing:
        users = [j for j, src in sources.items() if src and set(src) & set(missing)]
        raise ValueError(
            f"{where}: joint map {jm.name!r} needs BVH joint(s) {missing} (for hriml joints {users} of layout "
            f"{lay.name}), which the file does not have; its joints are {list(bvh.joint_names)}"
        )

    world = bvh_to_world(forward_kinematics(bvh, needed, mode)) * scale_m
    col = {n: k for k, n in enumerate(needed)}
    poses = np.full((bvh.motion.shape[0], lay.n_joints, 3), np.nan)
    for k, j in enumerate(lay.joints):
        src = sources[j]
        if src:
            poses[:, k] = world[:, [col[n] for n in src]].mean(axis=1)

    if n_bad:
        mapped = [k for k, j in enumerate(lay.joints) if sources[j]]
        n_missing = int((~np.isfinite(poses[:, mapped]).all(axis=(1, 2))).sum())
        log.warning(
            "%s: %d of %d frames hold nan/inf channel values (first: %s); the joints they move are missing "
            "(NaN, confidence 0): %d frame(s) of the %s poses miss a joint",
            where, n_bad, len(poses), first_bad, n_missing, lay.name,
        )

    if check_units:
        check_arm_length(poses, lay, where, f"unit scale {scale_m:g} m per unit (joint map {jm.name!r})",
                         "the unit scale is likely wrong (pass scale=, or check_units=False for a non-human skeleton)")

    seq = MotionSequence(
        poses=poses.astype(np.float32),
        fps=bvh.fps,
        layout=lay.name,
        source=where,
        meta={
            "format": "bvh",
            "joint_map": jm.name,
            "scale_m_per_unit": scale_m,
            "root_offset": mode,
            "file_fps": bvh.fps,
            "file_frame_time": bvh.info.frame_time,
            "file_frames": bvh.info.n_frames,
            "non_finite_frames": n_bad,
            "bvh_joints": {j: list(s) if s else None for j, s in sources.items()},
            "frame": "world: metres, z up; (x, y, z)_bvh -> (x, -z, y)",
        },
    )
    if fps is not None:
        seq = resample(seq, float(fps))
    return seq
