"""The one container every loader and generator returns: a timed pose sequence in a named layout.

Frame convention (``world``): metres, z up, x/y horizontal. Loaders of Y-up formats (BVH) rotate into it.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from hriml.data.plausibility import check_output_frames
from hriml.skeleton import check_poses, convert_layout, get_layout

__all__ = ["MotionSequence", "resample"]


@dataclass
class MotionSequence:
    """One person's motion: ``poses`` ``(T, J, 3)`` float32 metres in the ``world`` frame (z up).

    ``fps`` is the (uniform) frame rate. A missing joint is NaN in ``poses`` and 0 in ``confidence``.
    """

    poses: np.ndarray
    fps: float
    layout: str
    subject: str = ""
    task: str = ""
    speed: str = ""
    source: str = ""
    confidence: np.ndarray | None = None
    meta: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.layout = get_layout(self.layout).name
        what = f"poses of {self.source or 'sequence'}"
        self.poses = check_poses(self.poses, self.layout, what)
        if not (np.isfinite(self.fps) and self.fps > 0):
            raise ValueError(f"{what}: fps must be a positive number, got {self.fps!r}")
        self.fps = float(self.fps)
        if self.confidence is None:
            self.confidence = np.isfinite(self.poses).all(axis=-1).astype(np.float32)
        else:
            conf = np.asarray(self.confidence, dtype=np.float32)
            if conf.shape != self.poses.shape[:2]:
                raise ValueError(f"{what}: confidence must be shaped {self.poses.shape[:2]}, got {conf.shape}")
            self.confidence = conf

    def __len__(self) -> int:
        return self.poses.shape[0]

    @property
    def duration(self) -> float:
        """Seconds spanned from the first to the last frame."""
        return (len(self) - 1) / self.fps

    @property
    def times(self) -> np.ndarray:
        return np.arange(len(self), dtype=np.float64) / self.fps

    def to_layout(self, layout: str) -> MotionSequence:
        """The same motion in another layout (joints mapped by name, see ``skeleton.convert_layout``)."""
        dst = get_layout(layout).name
        if dst == self.layout:
            return self
        poses = convert_layout(self.poses, self.layout, dst)
        conf = convert_layout(np.repeat(self.confidence[..., None], 3, -1), self.layout, dst)[..., 0]
        return replace(self, poses=poses, layout=dst, confidence=conf)


def resample(seq: MotionSequence, fps: float, start_s: float = 0.0) -> MotionSequence:
    """Resample ``seq`` to ``fps`` by linear interpolation on the time axis (a named pipeline step).

    Used to bring INHARD's (and the synthetic generator's) 120 FPS down to the model's 15 FPS. Frame ``k``
    of the output is at ``start_s + k / fps`` seconds; the output spans the rest of the input's duration
    (``start_s`` in ``[0, 1 / fps)`` picks one of the sampling phases: the data's ``train_phases``). A NaN
    joint stays NaN (with confidence 0) wherever either neighbouring input frame is NaN.

    Refuses (``ValueError`` naming the sequence, before allocating) an output of more than
    :data:`~hriml.data.plausibility.MAX_FRAMES_PER_SAMPLE` frames per input frame: an upsampling that
    large means the input's frame rate is wrong (a BVH ``Frame Time`` of 1e6 s at 15 FPS: 15 M frames).
    """
    if not (np.isfinite(fps) and fps > 0):
        raise ValueError(f"resample: target fps must be positive, got {fps!r}")
    if not (np.isfinite(start_s) and 0 <= start_s < max(seq.duration, 1e-9)):
        raise ValueError(f"resample: start_s must be in [0, {seq.duration:.3g} s) for {seq.source or 'sequence'!r}, "
                         f"got {start_s!r}")
    if abs(fps - seq.fps) < 1e-9 and start_s == 0:
        return seq
    n_out = check_output_frames(
        np.floor((seq.duration - start_s) * fps + 1e-9) + 1, len(seq),
        f"resample({seq.source or 'sequence'!r}, fps={fps:g})",
        f"the input is {len(seq)} frames at {seq.fps:g} FPS ({seq.duration:.3g} s): check its frame rate",
    )
    t_out = start_s + np.arange(n_out) / fps
    pos = t_out * seq.fps  # fractional input index
    i0 = np.clip(np.floor(pos).astype(int), 0, len(seq) - 1)
    i1 = np.clip(i0 + 1, 0, len(seq) - 1)
    w = (pos - i0).astype(np.float32)[:, None, None]
    poses = (1 - w) * seq.poses[i0] + w * seq.poses[i1]
    conf = np.minimum(seq.confidence[i0], seq.confidence[i1])
    return replace(seq, poses=poses.astype(np.float32), fps=float(fps), confidence=conf.astype(np.float32))
