"""Rendered synthetic scene frames for the 3D pose CNN (seed 002 §3.3) and their Lightning data module.

- :class:`SceneFrames`: rendered synthetic scenes (:mod:`hriml.data.scenes`), 1-4 people each, split by scene
  seed (train, val and test scenes never share a seed, so they differ in people, bodies, placements and
  motion). Images (depth, thermal) are rendered once and kept as float16; the targets
  (:func:`hriml.data.pose3d_targets.encode_targets`, 3 ms a frame) are encoded when a frame is drawn, on the
  network's map grid (one map pixel per ``STRIDE`` image pixels, the grid of
  :meth:`hriml.models.pose3d.Pose3DNet.map_size`) and its PAF limbs (the PANOPTIC15 tree's bones).
- :class:`Pose3DDataModule`: train / val / test :class:`SceneFrames` for ``hriml-train task=pose3d``.
"""

from __future__ import annotations

import logging
import time

import lightning as L
import numpy as np
import torch
from torch.utils.data import DataLoader, Dataset

from hriml.data.pose3d_targets import encode_targets
from hriml.data.scenes import SceneCamera, make_scene_sequence, render
from hriml.skeleton import get_layout

__all__ = ["SceneFrames", "Pose3DDataModule", "STRIDE", "map_size", "pose_limbs"]

log = logging.getLogger("hriml.train")

STRIDE = 8  # image pixels per map pixel: the CNN's three stride-2 convolutions
_SPLIT_OFFSET = {"train": 0, "val": 500_000, "test": 900_000}  # scene seeds of each split never overlap


def map_size(height: int, width: int, stride: int = STRIDE) -> tuple[int, int]:
    """The target maps' size for an ``height x width`` image: ``ceil(n / stride)`` (three ceil halvings)."""
    return -(-int(height) // stride), -(-int(width) // stride)


def pose_limbs(layout: str = "PANOPTIC15") -> list[tuple[int, int]]:
    """The PAF limbs: ``(parent, child)`` joint pairs of the layout's tree (``N - 1`` of them)."""
    return [(p, c) for c, p in get_layout(layout).bones]


class SceneFrames(Dataset):
    """Rendered frames of ``n_scenes`` synthetic scenes: ``(image (C, H, W) float32, targets dict)``.

    Scene ``i`` has ``people[i % len(people)]`` people and scene seed ``seed + offset + i``; its frames are
    ``frames_per_scene`` frames at ``fps`` (one every ``1 / fps`` s). ``channels``: ``depth`` (metres) and/or
    ``thermal``. ``frames[k]`` also keeps the ground truth (``joints_2d``, ``joints_3d``, ``visible``) and,
    with ``keep_person_id``, the rendered ``person_id (H, W)`` buffer.
    """

    def __init__(self, n_scenes: int, frames_per_scene: int = 8, fps: float = 2.0, people=(1, 2, 3, 4),
                 seed: int = 0, split: str = "train", channels=("depth", "thermal"), camera: SceneCamera | None = None,
                 progress: bool = False, t_pose_share: float = 0.0, keep_person_id: bool = False):
        if n_scenes < 1 or frames_per_scene < 1:
            raise ValueError(f"SceneFrames: n_scenes and frames_per_scene must be >= 1, got {n_scenes}, "
                             f"{frames_per_scene}")
        people = [int(p) for p in people]
        if not people or any(not 1 <= p <= 4 for p in people):
            raise ValueError(f"SceneFrames: people must be counts in 1..4, got {people}")
        bad = [c for c in channels if c not in ("depth", "thermal")]
        if bad or not channels:
            raise ValueError(f"SceneFrames: channels must be a non-empty subset of [depth, thermal], got "
                             f"{list(channels)}")
        if split not in _SPLIT_OFFSET:
            raise ValueError(f"SceneFrames: split must be one of {list(_SPLIT_OFFSET)}, got {split!r}")
        self.channels = tuple(channels)
        self.camera = camera or SceneCamera.default()
        W, H = self.camera.image_size
        self.map_hw = map_size(H, W)
        self.limbs = pose_limbs()
        self.images, self.frames = [], []
        t0 = time.perf_counter()
        for i in range(n_scenes):
            n = people[i % len(people)]
            sseed = seed + _SPLIT_OFFSET[split] + i
            sc = make_scene_sequence(n, frames_per_scene / fps, fps=fps, seed=sseed, camera=self.camera,
                                     t_pose_share=t_pose_share)
            for k in range(min(frames_per_scene, sc.n_frames)):
                r = render(sc, k)
                self.images.append(np.stack([r[c] for c in self.channels]).astype(np.float16))
                self.frames.append({"scene": i, "frame": k, "n_people": n, "joints_2d": r["joints_2d"],
                                    "joints_3d": r["joints_3d"], "visible": r["visible"]})
                if keep_person_id:  # who is seen at each pixel: which person hides a hidden joint
                    self.frames[-1]["person_id"] = r["person_id"]
            if progress and (i + 1) % max(1, n_scenes // 5) == 0:
                log.info("rendering %s scenes: %d / %d (%.0f s)", split, i + 1, n_scenes, time.perf_counter() - t0)

    def __len__(self) -> int:
        return len(self.images)

    def targets(self, k: int) -> dict:
        f = self.frames[k]
        return encode_targets(f["joints_2d"], f["joints_3d"], f["visible"], self.limbs, self.map_hw)

    def __getitem__(self, k: int):
        t = self.targets(k)
        return torch.from_numpy(self.images[k].astype(np.float32)), {n: torch.from_numpy(v) for n, v in t.items()}


class Pose3DDataModule(L.LightningDataModule):
    """Train / val / test :class:`SceneFrames` (see the module doc); ``batch_size`` frames a step."""

    def __init__(self, train_scenes: int = 240, val_scenes: int = 12, test_scenes: int = 48,
                 frames_per_scene: int = 8, fps: float = 2.0, people=(1, 2, 3, 4), seed: int = 0,
                 batch_size: int = 8, channels=("depth", "thermal"), t_pose_share: float = 0.0):
        super().__init__()
        self.kw = {"frames_per_scene": frames_per_scene, "fps": fps, "people": tuple(people), "seed": seed,
                   "channels": tuple(channels), "t_pose_share": float(t_pose_share)}
        self.n = {"train": train_scenes, "val": val_scenes, "test": test_scenes}
        self.batch_size = int(batch_size)
        self._sets: dict[str, SceneFrames] = {}

    def dataset(self, split: str) -> SceneFrames:
        if split not in self._sets:
            self._sets[split] = SceneFrames(self.n[split], split=split, progress=True, **self.kw)
        return self._sets[split]

    def setup(self, stage: str | None = None) -> None:
        if stage in (None, "fit"):
            self.dataset("train"), self.dataset("val")

    def train_dataloader(self):
        return DataLoader(self.dataset("train"), batch_size=self.batch_size, shuffle=True, drop_last=True,
                          generator=torch.Generator().manual_seed(int(self.kw["seed"])))

    def val_dataloader(self):
        return DataLoader(self.dataset("val"), batch_size=self.batch_size, shuffle=False)
