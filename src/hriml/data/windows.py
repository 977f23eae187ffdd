"""Sliding windows over pose sequences: ``T_in`` past frames -> ``T_out`` future frames at the model's rate."""

from __future__ import annotations

import logging
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import torch
from torch.utils.data import Dataset

from hriml.data.sequence import MotionSequence

__all__ = ["frames_for", "WindowDataset", "DROP_REASONS"]

log = logging.getLogger(__name__)

#: The keys of :attr:`WindowDataset.dropped`, in the order a window is classified.
DROP_REASONS = ("missing past joints", "missing future joints")


def frames_for(seconds: float, fps: float) -> int:
    """Number of frames covering ``seconds`` at ``fps`` (2 s at 15 FPS -> 30)."""
    n = int(round(seconds * fps))
    if n < 1:
        raise ValueError(f"{seconds} s at {fps} FPS is less than one frame")
    return n


class WindowDataset(Dataset):
    """All windows of ``t_in + t_out`` consecutive complete frames, every ``stride`` frames.

    Items are ``(past, future)`` float32 tensors shaped ``(t_in, J, 3)`` and ``(t_out, J, 3)``. Windows that
    contain a missing (NaN) joint are skipped: the forecaster cannot take NaN. What was left out is kept:

    - ``dropped``: ``{reason: number of candidate windows}`` with the keys of :data:`DROP_REASONS`, always
      both, zero included: ``"missing past joints"`` (a frame of the past window misses a joint) and
      ``"missing future joints"`` (the past is complete, a future frame misses a joint). Each dropped
      window is counted once, under the first reason that applies.
    - ``n_skipped``: their sum; ``n_candidates``: all windows the sequences' lengths allow (kept + dropped).
    - ``n_short``: sequences shorter than one window (``t_in + t_out`` frames), which give no candidate.

    When any window is dropped or any sequence is too short, one warning is logged naming the dataset
    (``name``) with these counts.

    Observed inputs: a sequence whose ``meta["observed"]`` holds an array shaped like its ``poses`` (what a
    sensing rig delivers, frame-aligned, see ``hriml.data.observed``) gives ``(observed past, clean future)``
    items: the past window is read from ``meta["observed"]``, the future from ``poses``. A window is then
    valid when all its frames are complete in both arrays (a frame missing in either counts as missing).
    """

    def __init__(self, seqs: Sequence[MotionSequence], t_in: int, t_out: int, stride: int = 1, name: str = "data"):
        if not seqs:
            raise ValueError(f"{name}: no sequences to window")
        fps = {s.fps for s in seqs}
        layouts = {s.layout for s in seqs}
        if len(fps) != 1 or len(layouts) != 1:
            raise ValueError(f"{name}: sequences must share one frame rate and layout, got {fps} and {layouts}")
        self.fps, self.layout = fps.pop(), layouts.pop()
        self.t_in, self.t_out, self.name = int(t_in), int(t_out), name
        span = self.t_in + self.t_out
        self._data = [torch.from_numpy(np.ascontiguousarray(s.poses)) for s in seqs]
        self._names = [_source_name(s, k) for k, s in enumerate(seqs)]
        observed = [None if s.meta.get("observed") is None else np.asarray(s.meta["observed"], np.float32)
                    for s in seqs]
        for s, obs in zip(seqs, observed):
            if obs is not None and obs.shape != s.poses.shape:
                raise ValueError(f"{name}: meta['observed'] of sequence {s.source or '?'} (subject {s.subject or '?'}) "
                                 f"is shaped {obs.shape}, expected its poses' shape {s.poses.shape}")
        # the past windows' source: the observed inputs where a sequence has them, else its own poses
        self._past = [None if o is None else torch.from_numpy(np.ascontiguousarray(o)) for o in observed]
        self.observed = any(o is not None for o in observed)
        index: list[tuple[int, int]] = []
        self.dropped = dict.fromkeys(DROP_REASONS, 0)
        self.n_short = 0
        for k, s in enumerate(seqs):
            if len(s) < span:
                self.n_short += 1
                continue
            ok = np.isfinite(s.poses).all(axis=(1, 2))
            if observed[k] is not None:
                ok &= np.isfinite(observed[k]).all(axis=(1, 2))
            index += self._windows(k, ok, stride)
        self.n_skipped = sum(self.dropped.values())
        self.n_candidates = len(index) + self.n_skipped
        if not index:
            longest = max(len(s) for s in seqs)
            raise ValueError(
                f"{name}: no complete window of {self.t_in}+{self.t_out} frames at {self.fps:g} FPS "
                f"(longest sequence has {longest} frames; {self._drop_text()})"
            )
        if self.n_skipped or self.n_short:
            log.warning("%s: %d of %d windows of %d+%d frames kept; %s", name, len(index), self.n_candidates,
                        self.t_in, self.t_out, self._drop_text())
        self._index = np.asarray(index, dtype=np.int64)

    def _windows(self, k: int, ok: np.ndarray, stride: int) -> list[tuple[int, int]]:
        """Starts of the complete windows of sequence ``k`` (``ok``: its complete frames); the others are
        counted in ``self.dropped``."""
        # frames missing a joint before a frame, by a cumulative sum: a range [a, b) is complete when equal
        bad = np.concatenate([[0], np.cumsum(~ok)])
        starts = np.arange(0, len(ok) - self.t_in - self.t_out + 1, stride)
        past_bad = bad[starts + self.t_in] > bad[starts]
        future_bad = ~past_bad & (bad[starts + self.t_in + self.t_out] > bad[starts + self.t_in])
        self.dropped["missing past joints"] += int(past_bad.sum())
        self.dropped["missing future joints"] += int(future_bad.sum())
        return [(k, int(a)) for a in starts[~past_bad & ~future_bad]]

    def _drop_text(self) -> str:
        parts = [f"{n} dropped for {reason}" for reason, n in self.dropped.items()]
        return ", ".join(parts) + f", {self.n_short} sequence(s) shorter than a window"

    def __len__(self) -> int:
        return len(self._index)

    def __getitem__(self, i: int) -> tuple[torch.Tensor, torch.Tensor]:
        k, start = self._index[i]
        w = self._data[k][start : start + self.t_in + self.t_out]
        past = self._past[k]
        if past is not None:
            return past[start : start + self.t_in], w[self.t_in :]
        return w[: self.t_in], w[self.t_in :]

    def sequence_of(self, i: int) -> int:
        """Index of the sequence window ``i`` comes from."""
        return int(self._index[i, 0])

    def sequence_indices(self) -> np.ndarray:
        """``(len(self),)``: the sequence index of every window, in window order."""
        return np.asarray(self._index)[:, 0].astype(np.int64)

    def source_name(self, k: int) -> str:
        """What sequence ``k`` is called in per-file tables: its file's name, else its subject (and segment)."""
        return self._names[k]


def _source_name(s: MotionSequence, k: int) -> str:
    """A file's name (with its segment when a recording was split at gaps), else the subject, else ``seq<k>``."""
    name = Path(s.source).name if s.source and s.source != "synthetic" else (s.subject or f"seq{k}")
    meta = s.meta if isinstance(s.meta, dict) else {}
    if meta.get("n_segments", 1) > 1:
        name += f" [segment {meta.get('segment', 0) + 1}/{meta['n_segments']}]"
    return name
