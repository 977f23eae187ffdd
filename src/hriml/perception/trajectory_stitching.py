"""Trajectory stitching of tracked people (seed 003 §II-D), written here: it is the seed's own component.

The tracker publishes one pose per track per update. The stitcher groups poses by track id, orders them by
time and, where several poses share one timestamp (noisy detectors or trackers, the seed's footnote 4),
keeps the one with the smallest distance to its neighbours: distance to the previous kept pose plus distance
to the mean of the next timestamp's poses (the first pose of a track only has a next neighbour, the last
only a previous one). Trajectories are published incrementally, in chunks with a sequence id per track, so
that concatenating all chunks of a track in sequence order gives the complete trajectory
(:func:`reassemble`); the last chunk of a track is marked ``final`` once the track has had no update for
``timeout_s`` (or :meth:`TrajectoryStitcher.end` is called).

Online, a timestamp's pose can only be chosen once the next timestamp has arrived, so a chunk lags one
timestamp behind the tracker. A pose older than the last timestamp already chosen for its track is
dropped and counted (``late_dropped``); poses that arrive out of order but before that point are sorted in.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field

import numpy as np


@dataclass(frozen=True)
class Chunk:
    """One published piece of a trajectory: poses ``xy`` ``(n, 2)`` at times ``t`` ``(n,)`` of ``track_id``."""

    track_id: int | str
    seq: int
    t: np.ndarray
    xy: np.ndarray
    final: bool = False


@dataclass(frozen=True)
class Trajectory:
    """A complete trajectory: times ``(n,)`` strictly increasing, positions ``(n, 2)`` (metres, tracker frame)."""

    track_id: int | str
    t: np.ndarray
    xy: np.ndarray

    @property
    def start(self) -> float:
        return float(self.t[0]) if len(self.t) else math.nan

    @property
    def end(self) -> float:
        return float(self.t[-1]) if len(self.t) else math.nan

    @property
    def length_m(self) -> float:
        """Path length in metres."""
        return float(np.linalg.norm(np.diff(self.xy, axis=0), axis=1).sum()) if len(self.t) > 1 else 0.0


def _check_pose(track_id, t, xy) -> tuple[float, np.ndarray]:
    p = np.asarray(xy, dtype=np.float64)
    if p.shape != (2,):
        raise ValueError(f"trajectory stitching: pose of track {track_id!r} must be (x, y), got shape {p.shape}")
    if not (math.isfinite(float(t)) and np.isfinite(p).all()):
        raise ValueError(f"trajectory stitching: pose of track {track_id!r} at t={t} is not finite: {p.tolist()}")
    return float(t), p


def _choose(candidates: Sequence[np.ndarray], prev: np.ndarray | None, nxt: np.ndarray | None) -> np.ndarray:
    """Among poses of one timestamp, the one closest to its neighbours (seed 003 §II-D)."""
    if len(candidates) == 1:
        return candidates[0]
    c = np.stack(candidates)
    cost = np.zeros(len(c))
    if prev is not None:
        cost += np.linalg.norm(c - prev, axis=1)
    if nxt is not None:
        cost += np.linalg.norm(c - nxt, axis=1)
    return c[int(np.argmin(cost))]  # ties: the first recorded


def validate_poses(t: Sequence[float], xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Offline validation of one track's poses: order by time, one pose per timestamp (see module docstring).

    ``t`` ``(n,)``, ``xy`` ``(n, 2)``; returns strictly increasing times and their chosen poses.
    """
    t = np.asarray(t, dtype=np.float64)
    xy = np.asarray(xy, dtype=np.float64)
    if t.ndim != 1 or xy.shape != (len(t), 2):
        raise ValueError(f"validate_poses: expected t (n,) and xy (n, 2), got {t.shape} and {xy.shape}")
    if not (np.isfinite(t).all() and np.isfinite(xy).all()):
        raise ValueError("validate_poses: times and positions must be finite")
    if len(t) == 0:
        return t, xy.reshape(0, 2)
    order = np.argsort(t, kind="stable")
    t, xy = t[order], xy[order]
    times, starts = np.unique(t, return_index=True)
    groups = np.split(xy, starts[1:])
    out = np.empty((len(times), 2))
    prev = None
    for i, g in enumerate(groups):
        nxt = groups[i + 1].mean(axis=0) if i + 1 < len(groups) else None
        prev = out[i] = _choose(list(g), prev, nxt)
    return times, out


@dataclass
class _Buffer:
    pending: dict[float, list[np.ndarray]] = field(default_factory=dict)  # timestamp -> candidates
    chosen_t: list[float] = field(default_factory=list)  # chosen, not yet published
    chosen_xy: list[np.ndarray] = field(default_factory=list)
    last_chosen: np.ndarray | None = None
    last_chosen_t: float = -math.inf
    seq: int = 0
    last_update: float = -math.inf


class TrajectoryStitcher:
    """Incremental stitcher: :meth:`add` poses as the tracker publishes them, collect :class:`Chunk` s.

    ``chunk_size``: poses per published chunk (the last chunk of a track may be shorter);
    ``timeout_s``: a track with no update for this long (in the poses' own clock, checked in :meth:`add`
    and :meth:`tick`) is finished: its remaining poses go out in a ``final`` chunk.
    """

    def __init__(self, chunk_size: int = 20, timeout_s: float = 2.0):
        if int(chunk_size) < 1:
            raise ValueError(f"TrajectoryStitcher: chunk_size must be >= 1, got {chunk_size}")
        if not timeout_s > 0:
            raise ValueError(f"TrajectoryStitcher: timeout_s must be > 0, got {timeout_s}")
        self.chunk_size = int(chunk_size)
        self.timeout_s = float(timeout_s)
        self._tracks: dict[int | str, _Buffer] = {}
        self.late_dropped = 0
        self.finished: list[int | str] = []

    def add(self, track_id: int | str, t: float, xy) -> list[Chunk]:
        """Record one pose; returns the chunks that became ready (of this and of timed-out tracks)."""
        t, p = _check_pose(track_id, t, xy)
        out = self.tick(t, exclude=track_id)
        b = self._tracks.setdefault(track_id, _Buffer())
        if t <= b.last_chosen_t:
            self.late_dropped += 1
            return out
        b.pending.setdefault(t, []).append(p)
        b.last_update = max(b.last_update, t)
        # every pending timestamp but the newest has its next neighbour: choose it
        times = sorted(b.pending)
        for i, ti in enumerate(times[:-1]):
            nxt = np.mean(b.pending[times[i + 1]], axis=0)
            self._commit(b, ti, _choose(b.pending.pop(ti), b.last_chosen, nxt))
        out += self._emit(track_id, b, final=False)
        return out

    def tick(self, now: float, exclude: int | str | None = None) -> list[Chunk]:
        """Finish the tracks with no update for ``timeout_s`` before ``now``."""
        out: list[Chunk] = []
        for tid in [k for k, b in self._tracks.items() if k != exclude and now - b.last_update > self.timeout_s]:
            out += self.end(tid)
        return out

    def end(self, track_id: int | str) -> list[Chunk]:
        """Finish one track now: choose its last timestamp, publish what is left as the ``final`` chunk."""
        b = self._tracks.pop(track_id, None)
        if b is None:
            return []
        for ti in sorted(b.pending):  # at most one timestamp left
            self._commit(b, ti, _choose(b.pending.pop(ti), b.last_chosen, None))
        self.finished.append(track_id)
        return self._emit(track_id, b, final=True)

    def end_all(self) -> list[Chunk]:
        out: list[Chunk] = []
        for tid in list(self._tracks):
            out += self.end(tid)
        return out

    @staticmethod
    def _commit(b: _Buffer, t: float, p: np.ndarray) -> None:
        b.chosen_t.append(t)
        b.chosen_xy.append(p)
        b.last_chosen, b.last_chosen_t = p, t

    def _emit(self, track_id, b: _Buffer, final: bool) -> list[Chunk]:
        out = []
        while len(b.chosen_t) >= self.chunk_size or (final and (b.chosen_t or not out)):
            n = min(self.chunk_size, len(b.chosen_t))
            last = final and n == len(b.chosen_t)
            out.append(Chunk(track_id, b.seq, np.array(b.chosen_t[:n]), np.array(b.chosen_xy[:n]).reshape(n, 2), last))
            del b.chosen_t[:n], b.chosen_xy[:n]
            b.seq += 1
            if last:
                break
        return out


def reassemble(chunks: Iterable[Chunk]) -> dict[int | str, Trajectory]:
    """Concatenate chunks per track in sequence order; a clear error for a missing or repeated sequence id."""
    by_track: dict[int | str, list[Chunk]] = {}
    for c in chunks:
        by_track.setdefault(c.track_id, []).append(c)
    out = {}
    for tid, cs in by_track.items():
        cs = sorted(cs, key=lambda c: c.seq)
        seqs = [c.seq for c in cs]
        if seqs != list(range(len(cs))):
            raise ValueError(f"reassemble: track {tid!r} has chunk sequence ids {seqs}, expected 0..{len(cs) - 1}")
        t = np.concatenate([c.t for c in cs])
        xy = np.concatenate([c.xy.reshape(-1, 2) for c in cs])
        out[tid] = Trajectory(tid, t, xy)
    return out
