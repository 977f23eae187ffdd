"""Maps from hriml joint names to the joints of BVH skeletons, with each skeleton's unit scale.

A :class:`JointMap` says, for every joint of the hriml layouts (``INHARD17`` and its subset ``UPPER8``),
which BVH joint gives its position, or which *several* BVH joints to average when the skeleton has no
such joint (PyMO's file has no neck: its neck is the midpoint of the two shoulders). It also carries the
skeleton's default unit scale (metres per file unit) and how the root's position channels combine with
the root's ``OFFSET`` (see :data:`ROOT_OFFSET_MODES`).

Built-in maps (``get_joint_map(name)``):

==========  =====================================================  ============================  ========
name        skeleton                                               scale (m per unit)            root
==========  =====================================================  ============================  ========
``cmu``     raw CMU mocap (ASF/AMC converted, e.g. ``01_01.bvh``)  0.0254 / 0.45 = 0.05644       replace
``cc_base`` CMU motion retargeted to a Character Creator avatar    0.01 (cm)                     add
``pymo``    PyMO demo skeleton (no neck joint)                     0.0254 (inches)               replace
``inhard``  Perception Neuron (Axis) skeleton, as in INHARD        0.01 (cm)                     replace
==========  =====================================================  ============================  ========

Where the numbers come from (measured on the files in ``tests/data``):
- CMU's ASF files declare ``:units ... length 0.45``: one unit is 1/0.45 inch = 0.05644 m. The upper arm is 4.98
  units = 0.281 m, the forearm 3.48 units = 0.197 m, the standing hip height 17.9 units = 1.01 m.
- CC_Base offsets are centimetres: upper arm 25.2, forearm 25.7, hip height 105.2.
- PyMO's file is in inches: upper arm 10.71 in = 0.272 m, forearm 8.50 in = 0.216 m.
- Perception Neuron's Axis software exports centimetres.

In the BVH's own joint names, the "Arm" joint (``LeftArm``, ``CC_Base_L_Upperarm``) is the shoulder
(glenohumeral joint, the head of the upper arm), the "ForeArm" joint is the elbow and the "Hand" joint
is the wrist; ``UpLeg``/``Thigh`` is the hip, ``Leg``/``Calf`` the knee and ``Foot`` the ankle.

Hand-written: these tables are facts about particular files, which no library holds.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field

from hriml.skeleton import INHARD17, LAYOUTS, Layout, get_layout

__all__ = [
    "JointMap",
    "JOINT_MAPS",
    "ROOT_OFFSET_MODES",
    "get_joint_map",
    "detect_joint_map",
    "make_joint_map",
]

#: How a root joint's position channels combine with its ``OFFSET``:
#: ``"replace"`` — the channels are the root's position (as pybvh and bvhio read them; right for the CMU
#: and PyMO files, whose feet then touch the floor); ``"add"`` — the channels are a displacement from
#: the ``OFFSET`` (the CC_Base files: read with "replace", their feet would be 0.9 m below the floor).
ROOT_OFFSET_MODES = ("replace", "add")


@dataclass(frozen=True)
class JointMap:
    """Which BVH joint(s) give each hriml joint, plus the skeleton's units.

    ``joints[hriml_name]`` is a tuple of BVH joint names whose positions are averaged (one name for a
    direct match, several for a derived joint such as a neck between two shoulders), or ``None`` when
    the skeleton has no such joint (the loader then gives NaN with confidence 0).
    ``scale`` is metres per file unit; ``root_offset`` one of :data:`ROOT_OFFSET_MODES`.
    """

    name: str
    joints: Mapping[str, tuple[str, ...] | None]
    scale: float
    root_offset: str = "replace"
    description: str = ""
    signature: tuple[str, ...] = field(default=(), compare=False)

    def __post_init__(self) -> None:
        norm: dict[str, tuple[str, ...] | None] = {}
        for key, val in dict(self.joints).items():
            if val is None:
                norm[key] = None
            elif isinstance(val, str):
                norm[key] = (val,)
            else:
                names = tuple(val)
                if not names or not all(isinstance(n, str) and n for n in names):
                    raise ValueError(
                        f"joint map {self.name!r}: entry {key!r} must be a BVH joint name, a non-empty list of "
                        f"names to average, or None; got {val!r}"
                    )
                norm[key] = names
        object.__setattr__(self, "joints", norm)
        object.__setattr__(self, "scale", check_scale(self.scale, f"joint map {self.name!r}"))
        if self.root_offset not in ROOT_OFFSET_MODES:
            raise ValueError(
                f"joint map {self.name!r}: root_offset must be one of {ROOT_OFFSET_MODES}, got {self.root_offset!r}"
            )

    def sources(self, joint: str) -> tuple[str, ...] | None:
        """The BVH joints averaged for hriml joint ``joint`` (``None``: not in this skeleton)."""
        if joint not in self.joints:
            raise ValueError(
                f"joint map {self.name!r} has no entry for hriml joint {joint!r}; add it "
                f"(a BVH joint name, a list of names to average, or None for 'not available')"
            )
        return self.joints[joint]

    def required_bvh_joints(self, layout: str | Layout) -> list[str]:
        """All BVH joint names this map reads for ``layout``, in first-use order."""
        lay = get_layout(layout)
        out: list[str] = []
        for j in lay.joints:
            for name in self.sources(j) or ():
                if name not in out:
                    out.append(name)
        return out

    def with_scale(self, scale: float) -> JointMap:
        """The same map with another unit scale (metres per file unit)."""
        return JointMap(self.name, self.joints, scale, self.root_offset, self.description, self.signature)


def check_scale(scale: object, what: str) -> float:
    """``scale`` as a positive finite float, or a ``ValueError`` naming ``what``."""
    msg = f"{what}: unit scale must be a positive finite number of metres per file unit, got {scale!r}"
    if isinstance(scale, (bool, str, bytes)):
        raise ValueError(msg)
    try:
        val = float(scale)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise ValueError(msg) from None
    if not (0 < val < float("inf")):
        raise ValueError(msg)
    return val


def _limbs(shoulder: str, elbow: str, wrist: str, hip: str, knee: str, ankle: str, right: str, left: str) -> dict:
    out: dict[str, str] = {}
    for side, word in (("r", right), ("l", left)):
        out[f"{side}_shoulder"] = shoulder.format(word)
        out[f"{side}_elbow"] = elbow.format(word)
        out[f"{side}_wrist"] = wrist.format(word)
        out[f"{side}_hip"] = hip.format(word)
        out[f"{side}_knee"] = knee.format(word)
        out[f"{side}_ankle"] = ankle.format(word)
    return out


CMU = JointMap(
    "cmu",
    {
        "pelvis": "Hips",
        "spine": "Spine",
        "chest": "Spine1",
        "neck": "Neck1",
        "head": "Head",
        **_limbs("{}Arm", "{}ForeArm", "{}Hand", "{}UpLeg", "{}Leg", "{}Foot", "Right", "Left"),
    },
    scale=0.0254 / 0.45,
    root_offset="replace",
    description="raw CMU mocap skeleton (31 joints, Hips/LowerBack/Spine/Spine1/Neck/Neck1/Head); 1 unit = 1/0.45 in",
    signature=("LHipJoint", "RHipJoint", "LowerBack", "Neck1"),
)

CC_BASE = JointMap(
    "cc_base",
    {
        "pelvis": "CC_Base_Hip",
        "spine": "CC_Base_Spine01",
        "chest": "CC_Base_Spine02",
        "neck": "CC_Base_NeckTwist01",
        "head": "CC_Base_Head",
        **_limbs(
            "CC_Base_{}_Upperarm",
            "CC_Base_{}_Forearm",
            "CC_Base_{}_Hand",
            "CC_Base_{}_Thigh",
            "CC_Base_{}_Calf",
            "CC_Base_{}_Foot",
            "R",
            "L",
        ),
    },
    scale=0.01,
    root_offset="add",
    description="Character Creator (CC_Base_*) rig, centimetres; root channels are displacements from its OFFSET",
    signature=("CC_Base_Hip", "CC_Base_Head"),
)

PYMO = JointMap(
    "pymo",
    {
        "pelvis": "Hips",
        "spine": "Spine",
        # No chest or neck joint: both clavicles start at one point 10 in above Spine (the chest), and
        # the neck is the midpoint of the two shoulder joints, 1-4 cm from that point.
        "chest": ("LeftShoulder", "RightShoulder"),
        "neck": ("LeftArm", "RightArm"),
        "head": "Head",
        **_limbs("{}Arm", "{}ForeArm", "{}Hand", "{}UpLeg", "{}Leg", "{}Foot", "Right", "Left"),
    },
    scale=0.0254,
    root_offset="replace",
    description="PyMO demo skeleton (23 joints, no neck: neck = midpoint of the shoulders), inches",
    signature=("Hips", "Spine", "Head", "LeftArm", "RightArm"),
)

INHARD = JointMap(
    "inhard",
    {
        "pelvis": "Hips",  # 0
        "spine": "Spine",  # 7
        "chest": "Spine3",  # 10, where the clavicles attach
        "neck": "Neck",  # 11
        "head": "Head",  # 12
        # RightShoulder (13) is the clavicle; RightArm 14 / RightForeArm 15 / RightHand 16 (left: 37-39)
        **_limbs("{}Arm", "{}ForeArm", "{}Hand", "{}UpLeg", "{}Leg", "{}Foot", "Right", "Left"),
    },
    scale=0.01,
    root_offset="replace",
    description="Perception Neuron (Axis) skeleton as recorded in INHARD: Spine..Spine3, Neck, Head; centimetres",
    signature=("Spine3", "Neck", "Head", "RightShoulder", "LeftShoulder"),
)

JOINT_MAPS: dict[str, JointMap] = {m.name: m for m in (CMU, CC_BASE, PYMO, INHARD)}


def get_joint_map(name: str | JointMap) -> JointMap:
    """The built-in map ``name`` (case-insensitive), or ``name`` itself if it is a :class:`JointMap`."""
    if isinstance(name, JointMap):
        return name
    key = str(name).lower()
    if key not in JOINT_MAPS:
        raise ValueError(f"unknown joint map {name!r}; expected one of {sorted(JOINT_MAPS)} or 'auto' or a dict")
    return JOINT_MAPS[key]


def make_joint_map(
    joints: Mapping[str, str | Iterable[str] | None],
    scale: float,
    root_offset: str = "replace",
    name: str = "custom",
) -> JointMap:
    """A map from a plain dict ``{hriml joint: BVH joint | [BVH joints to average] | None}``."""
    known = {j for lay in LAYOUTS.values() for j in lay.joints}
    unknown = [k for k in joints if k not in known]
    if unknown:
        raise ValueError(f"joint map {name!r}: unknown hriml joint name(s) {unknown}; known are {sorted(known)}")
    return JointMap(name, {k: (v if v is None or isinstance(v, str) else tuple(v)) for k, v in joints.items()},
                    scale, root_offset)


def detect_joint_map(joint_names: Iterable[str], what: str = "BVH file") -> JointMap:
    """Guess the built-in map from a skeleton's joint names.

    Rules, in order: any ``CC_Base_*`` joint -> ``cc_base``; CMU's ``LHipJoint``/``LowerBack``/``Neck1``
    -> ``cmu``; Perception Neuron's ``Spine3`` + ``Neck`` + clavicles -> ``inhard``; ``Hips``, ``Spine``,
    ``Head`` and both ``Arm`` joints but no neck joint -> ``pymo``. Otherwise a ``ValueError`` that lists
    the joint names, so the caller can pass ``joint_map=`` explicitly.
    """
    names = set(joint_names)
    if any(n.startswith("CC_Base_") for n in names):
        return CC_BASE
    if set(CMU.signature) <= names:
        return CMU
    if set(INHARD.signature) <= names:
        return INHARD
    if set(PYMO.signature) <= names and not names & {"Neck", "Neck1"}:
        return PYMO
    raise ValueError(
        f"{what}: cannot tell which skeleton this is from its joint names {sorted(names)}; pass "
        f"joint_map= one of {sorted(JOINT_MAPS)} or a dict {{hriml joint: BVH joint(s)}} with scale="
    )


def _check_builtin_maps() -> None:
    # every built-in map covers every joint of INHARD17 (and so of UPPER8, its subset)
    for m in JOINT_MAPS.values():
        missing = [j for j in INHARD17.joints if j not in m.joints]
        assert not missing, (m.name, missing)


_check_builtin_maps()
