"""Joint layouts and the mappings between them.

A *layout* is an ordered list of joint names plus a parent per joint (for bones). Poses in hriml are
``float32`` arrays shaped ``(T, J, 3)`` in metres whose joint axis follows one named layout.

Layouts:
- ``INHARD17``: the 17 body joints the pose-prediction seed takes from INHARD (Perception Neuron skeleton,
  reduced): pelvis, spine, chest, neck, head, both shoulders/elbows/wrists, hips, knees, ankles.
- ``UPPER8``: the seed's eight upper-body joints (head, neck, shoulders, elbows, wrists), which is what the
  thermal + depth sensing system delivers.

Hand-written: this is plain bookkeeping no library provides for these layouts.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["Layout", "INHARD17", "UPPER8", "LAYOUTS", "get_layout", "convert_layout"]


@dataclass(frozen=True)
class Layout:
    """An ordered joint layout. ``parents[i]`` is the index of joint ``i``'s parent, -1 for the root."""

    name: str
    joints: tuple[str, ...]
    parents: tuple[int, ...]

    def __post_init__(self) -> None:
        if len(self.joints) != len(self.parents):
            raise ValueError(f"layout {self.name}: {len(self.joints)} joints but {len(self.parents)} parents")
        if len(set(self.joints)) != len(self.joints):
            raise ValueError(f"layout {self.name}: duplicate joint names")

    @property
    def n_joints(self) -> int:
        return len(self.joints)

    def index(self, joint: str) -> int:
        try:
            return self.joints.index(joint)
        except ValueError:
            raise KeyError(f"layout {self.name} has no joint {joint!r}; it has {list(self.joints)}") from None

    @property
    def bones(self) -> list[tuple[int, int]]:
        """``(child, parent)`` index pairs, one per non-root joint."""
        return [(i, p) for i, p in enumerate(self.parents) if p >= 0]

    def bone_lengths(self, poses: np.ndarray) -> np.ndarray:
        """Bone lengths per frame, shape ``(T, n_bones)``, for poses ``(T, J, 3)`` in this layout."""
        poses = check_poses(poses, self, "poses")
        child = [c for c, _ in self.bones]
        parent = [p for _, p in self.bones]
        return np.linalg.norm(poses[:, child] - poses[:, parent], axis=-1)


def _layout(name: str, spec: list[tuple[str, str | None]]) -> Layout:
    joints = tuple(j for j, _ in spec)
    parents = tuple(-1 if p is None else joints.index(p) for _, p in spec)
    return Layout(name, joints, parents)


INHARD17 = _layout(
    "INHARD17",
    [
        ("pelvis", None),
        ("spine", "pelvis"),
        ("chest", "spine"),
        ("neck", "chest"),
        ("head", "neck"),
        ("r_shoulder", "chest"),
        ("r_elbow", "r_shoulder"),
        ("r_wrist", "r_elbow"),
        ("l_shoulder", "chest"),
        ("l_elbow", "l_shoulder"),
        ("l_wrist", "l_elbow"),
        ("r_hip", "pelvis"),
        ("r_knee", "r_hip"),
        ("r_ankle", "r_knee"),
        ("l_hip", "pelvis"),
        ("l_knee", "l_hip"),
        ("l_ankle", "l_knee"),
    ],
)

UPPER8 = _layout(
    "UPPER8",
    [
        ("neck", None),
        ("head", "neck"),
        ("r_shoulder", "neck"),
        ("r_elbow", "r_shoulder"),
        ("r_wrist", "r_elbow"),
        ("l_shoulder", "neck"),
        ("l_elbow", "l_shoulder"),
        ("l_wrist", "l_elbow"),
    ],
)

LAYOUTS: dict[str, Layout] = {lay.name: lay for lay in (INHARD17, UPPER8)}


def get_layout(layout: str | Layout) -> Layout:
    """The layout named ``layout`` (case-insensitive), or ``layout`` itself if it is one already."""
    if isinstance(layout, Layout):
        return layout
    key = str(layout).upper()
    if key not in LAYOUTS:
        raise KeyError(f"unknown joint layout {layout!r}; expected one of {sorted(LAYOUTS)}")
    return LAYOUTS[key]


def check_poses(poses: np.ndarray, layout: str | Layout, what: str = "poses", allow_nan: bool = True) -> np.ndarray:
    """Validate a ``(T, J, 3)`` pose array against ``layout``; return it as ``float32``.

    Raises ``ValueError`` naming ``what`` and the expected shape.
    """
    lay = get_layout(layout)
    arr = np.asarray(poses)
    if arr.ndim != 3 or arr.shape[1] != lay.n_joints or arr.shape[2] != 3:
        raise ValueError(
            f"{what}: expected shape (T, {lay.n_joints}, 3) for layout {lay.name}, got {tuple(arr.shape)}"
        )
    arr = arr.astype(np.float32, copy=False)
    if not allow_nan and not np.isfinite(arr).all():
        bad = np.argwhere(~np.isfinite(arr).all(axis=-1))[0]
        raise ValueError(
            f"{what}: NaN/inf at frame {bad[0]}, joint {lay.joints[bad[1]]!r}; this step needs complete poses"
        )
    return arr


def convert_layout(poses: np.ndarray, src: str | Layout, dst: str | Layout) -> np.ndarray:
    """Map poses ``(..., J_src, 3)`` from layout ``src`` to layout ``dst`` by joint name.

    Every joint of ``dst`` must exist in ``src`` (INHARD17 -> UPPER8 works, the reverse does not).
    """
    s, d = get_layout(src), get_layout(dst)
    arr = np.asarray(poses)
    if arr.shape[-2:] != (s.n_joints, 3):
        raise ValueError(f"poses: expected (..., {s.n_joints}, 3) for layout {s.name}, got {tuple(arr.shape)}")
    if s == d:
        return arr
    missing = [j for j in d.joints if j not in s.joints]
    if missing:
        raise ValueError(f"cannot convert layout {s.name} to {d.name}: {s.name} lacks joints {missing}")
    idx = [s.index(j) for j in d.joints]
    return arr[..., idx, :]
