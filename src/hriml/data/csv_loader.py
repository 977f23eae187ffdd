"""Timestamped joint tables (CSV) <-> :class:`~hriml.data.sequence.MotionSequence`.

Format: one row per sample; a time column (default ``timestamp``; seconds, or the unit ``time_units``
names: ``s``, ``ms``, ``us``, ``ns``) and, for every joint of the layout, the columns ``<joint>_x,
<joint>_y, <joint>_z`` with hriml joint names (``r_wrist_x``, ...), in the ``world`` frame (z up), in
metres or the unit ``units`` names (``m``, ``cm``, ``mm``, ``in``). Optional ``<joint>_conf`` columns
carry a confidence in [0, 1]. Other columns are ignored. An empty cell (or ``NaN``) is a missing value:
the joint is NaN in that sample, with confidence 0.

Units are checked, not trusted (``check_units=True``, :mod:`hriml.data.plausibility`): a median sample
rate outside 1-1000 Hz (millisecond timestamps read as seconds give 0.015 Hz) and a median bone length of
the layout outside 0.004-6 m (millimetres read as metres give bones of ~300 m) are refused with an error
that names the file, the measured value and the ``time_units`` / ``units`` that would fit.

Gaps: a step between two timestamps longer than ``max_gap_s`` (default 1 s) splits the recording into
segments; :func:`load_csv_segments` returns one sequence per segment, :func:`load_csv` (one sequence)
refuses a recording with such a gap unless ``max_gap_s=None``. No output is larger than the input
implies: more than 100 frames per sample is refused before anything is allocated.

Uneven timestamps (a sensor's jitter, dropped samples) are resampled by linear interpolation onto the
uniform grid ``t0 + k / fps`` that spans the segment, at ``fps`` (default: the median sample rate). An
output frame whose two neighbouring samples are not both present is NaN (confidence 0), so a gap is
never bridged silently; a frame that falls on a sample takes that sample as it is.

``save_csv`` writes the same format (seconds, metres) atomically (a temporary file in the target folder,
then ``os.replace``), so a crash never leaves a half-written table under the target name.
"""

from __future__ import annotations

import numbers
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from hriml.data.plausibility import (
    BONE_LENGTH_RANGE_M,
    DEFAULT_MAX_GAP_S,
    FRAME_RATE_RANGE_HZ,
    HUMAN_BONE_RANGE_M,
    check_output_frames,
    in_range,
    median_bone_length,
)
from hriml.data.sequence import MotionSequence
from hriml.files import atomic_write
from hriml.skeleton import get_layout

__all__ = [
    "UNITS",
    "TIME_UNITS",
    "DEFAULT_MAX_GAP_S",
    "load_csv",
    "load_csv_segments",
    "save_csv",
    "interpolate_uniform",
]

#: Metres per unit for the ``units`` argument.
UNITS = {"m": 1.0, "cm": 0.01, "mm": 0.001, "in": 0.0254}
#: Seconds per unit for the ``time_units`` argument.
TIME_UNITS = {"s": 1.0, "ms": 1e-3, "us": 1e-6, "ns": 1e-9}

_AXES = ("x", "y", "z")


def _numeric(df: pd.DataFrame, col: str, path: str) -> np.ndarray:
    """Column ``col`` as float64; empty cells are NaN; anything else that is not a number is an error."""
    raw = df[col]
    if pd.api.types.is_float_dtype(raw) or pd.api.types.is_integer_dtype(raw):
        return raw.to_numpy(dtype=np.float64)
    raw = raw.astype(object).where(raw.notna(), None)
    values = pd.to_numeric(raw.map(lambda v: v if v is None or isinstance(v, str) else str(v)), errors="coerce")
    bad = values.isna() & raw.notna()
    if bad.any():
        row = int(np.flatnonzero(bad.to_numpy())[0])
        raise ValueError(
            f"{path}: column {col!r}, data row {row + 1} (file line {row + 2}): {raw.iloc[row]!r} is not a number"
        )
    return values.to_numpy(dtype=np.float64)


def interpolate_uniform(t: np.ndarray, values: np.ndarray, t_out: np.ndarray) -> np.ndarray:
    """Linear interpolation of ``values`` ``(N, ...)`` sampled at increasing ``t`` ``(N,)`` onto ``t_out``.

    An output between two samples is NaN if either of them is NaN; an output on a sample (to 1e-9 of
    the local step) is that sample. ``t_out`` must lie within ``[t[0], t[-1]]``.
    """
    t = np.asarray(t, dtype=np.float64)
    values = np.asarray(values, dtype=np.float64)
    if len(t) == 1:
        return np.repeat(values[:1], len(t_out), axis=0)
    i0 = np.clip(np.searchsorted(t, t_out, side="right") - 1, 0, len(t) - 2)
    i1 = i0 + 1
    w = (t_out - t[i0]) / (t[i1] - t[i0])
    w = np.where(np.abs(w) < 1e-9, 0.0, np.where(np.abs(w - 1) < 1e-9, 1.0, w))
    shape = (-1,) + (1,) * (values.ndim - 1)
    w = w.reshape(shape)
    a, b = values[i0], values[i1]
    out = (1 - w) * a + w * b
    out = np.where(w == 0, a, np.where(w == 1, b, out))  # on a sample: its value, whatever the neighbour
    return out


def _check_options(where: str, fps, units: str, time_units: str, max_gap_s) -> None:
    if units not in UNITS:
        raise ValueError(f"load_csv({where!r}): units must be one of {sorted(UNITS)}, got {units!r}")
    if time_units not in TIME_UNITS:
        raise ValueError(f"load_csv({where!r}): time_units must be one of {sorted(TIME_UNITS)}, got {time_units!r}")
    if fps is not None and not _positive(fps):
        raise ValueError(f"load_csv({where!r}): fps must be a positive number, got {fps!r}")
    if max_gap_s is not None and not _positive(max_gap_s):
        raise ValueError(
            f"load_csv({where!r}): max_gap_s must be a positive number of seconds (or None: never split), "
            f"got {max_gap_s!r}"
        )


def _positive(x: object) -> bool:
    return isinstance(x, numbers.Real) and not isinstance(x, bool) and 0 < float(x) < float("inf")


def _read_table(p: Path, lay, time_column: str) -> pd.DataFrame:
    where = str(p)
    try:
        df = pd.read_csv(p, keep_default_na=False, na_values=["", "nan", "NaN", "NAN", "NA"], skipinitialspace=True)
    except pd.errors.EmptyDataError:
        raise ValueError(
            f"{where}: empty file; expected a header with {time_column!r} and <joint>_x/_y/_z columns"
        ) from None
    except (pd.errors.ParserError, UnicodeDecodeError) as e:
        raise ValueError(f"{where}: not a readable CSV table: {e}") from None
    df.columns = [str(c).strip() for c in df.columns]
    needed = [time_column] + [f"{j}_{a}" for j in lay.joints for a in _AXES]
    missing = [c for c in needed if c not in df.columns]
    if missing:
        raise ValueError(
            f"{where}: missing column(s) {missing} (layout {lay.name} needs {time_column!r} and "
            f"<joint>_x/_y/_z for joints {list(lay.joints)}); found columns {list(df.columns)}"
        )
    if len(df) == 0:
        raise ValueError(f"{where}: the table has a header but no rows")
    return df


def _timestamps(df: pd.DataFrame, time_column: str, time_units: str, where: str) -> np.ndarray:
    """The time column in seconds; finite and strictly increasing, or a ``ValueError`` naming the row."""
    t = _numeric(df, time_column, where)
    if not np.isfinite(t).all():
        row = int(np.flatnonzero(~np.isfinite(t))[0])
        raise ValueError(f"{where}: column {time_column!r}, data row {row + 1}: missing or infinite timestamp")
    dt = np.diff(t)
    if (dt <= 0).any():
        row = int(np.flatnonzero(dt <= 0)[0]) + 1
        raise ValueError(
            f"{where}: timestamps must increase strictly: data row {row + 1} has {time_column}={t[row]!r} after "
            f"{t[row - 1]!r} (row {row})"
        )
    return t * TIME_UNITS[time_units]


def _coordinates(df: pd.DataFrame, lay, units: str, where: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Positions ``(N, J, 3)`` in metres (NaN where a joint misses a coordinate), presence ``(N, J)`` and
    confidence ``(N, J)`` (the ``_conf`` columns where all are given, else presence)."""
    coords = np.stack(
        [np.stack([_numeric(df, f"{j}_{a}", where) for a in _AXES], axis=-1) for j in lay.joints], axis=1
    ) * UNITS[units]
    # a joint with any coordinate missing is missing as a whole
    present = np.isfinite(coords).all(axis=-1)
    conf = present.astype(np.float64)
    conf_cols = [f"{j}_conf" for j in lay.joints]
    if all(c in df.columns for c in conf_cols):
        conf = np.stack([_numeric(df, c, where) for c in conf_cols], axis=1)
        conf = np.where(present & np.isfinite(conf), np.clip(conf, 0.0, 1.0), 0.0)
    coords[~present] = np.nan
    return coords, present, conf


def _check_sample_rate(t_s: np.ndarray, time_units: str, where: str) -> None:
    """Refuse a median sample rate outside :data:`FRAME_RATE_RANGE_HZ`, naming the ``time_units`` that fit."""
    if len(t_s) < 2:
        return
    step = float(np.median(np.diff(t_s)))
    rate = 1.0 / step
    if in_range(rate, FRAME_RATE_RANGE_HZ):
        return
    raw = step / TIME_UNITS[time_units]
    fits = [u for u, k in TIME_UNITS.items() if in_range(1.0 / (raw * k), FRAME_RATE_RANGE_HZ)]
    hint = (f"if the timestamps are in {' or '.join(fits)}, pass " + " or ".join(f"time_units={u!r}" for u in fits)
            if fits else f"time_units is one of {sorted(TIME_UNITS)}")
    lo, hi = FRAME_RATE_RANGE_HZ
    raise ValueError(
        f"{where}: with time_units={time_units!r} the median timestamp step is {step:.4g} s, a sample rate of "
        f"{rate:.4g} Hz, outside the {lo:g}-{hi:g} Hz of a motion recording: {hint} "
        "(check_units=False loads it as it is)"
    )


def _check_body_size(coords: np.ndarray, lay, units: str, where: str) -> None:
    """Refuse a median bone length outside :data:`BONE_LENGTH_RANGE_M`, naming the ``units`` that fit."""
    length = median_bone_length(coords, lay)
    if length is None or in_range(length, BONE_LENGTH_RANGE_M):
        return
    raw = length / UNITS[units]
    fits = [u for u, k in UNITS.items() if u != units and in_range(raw * k, HUMAN_BONE_RANGE_M)]
    hint = (f"if the coordinates are in {' or '.join(fits)}, pass " + " or ".join(f"units={u!r}" for u in fits)
            if fits else f"units is one of {sorted(UNITS)}")
    lo, hi = BONE_LENGTH_RANGE_M
    raise ValueError(
        f"{where}: with units={units!r} the median bone length of layout {lay.name} is {length:.4g} m, "
        f"outside {lo:.3g}-{hi:.3g} m (a human's bones are {HUMAN_BONE_RANGE_M[0]:g}-{HUMAN_BONE_RANGE_M[1]:g} m): "
        f"{hint} (check_units=False loads it as it is)"
    )


def _default_fps(t_s: np.ndarray, where: str) -> float:
    """The median sample rate, rounded to an integer within 1e-6 (timestamps printed with finite digits)."""
    if len(t_s) < 2:
        raise ValueError(f"{where}: one sample gives no frame rate; pass fps=")
    fps = 1.0 / float(np.median(np.diff(t_s)))
    if round(fps) > 0 and abs(round(fps) - fps) < 1e-6 * fps:
        fps = float(round(fps))
    return fps


def _segments(t_s: np.ndarray, max_gap_s: float | None) -> list[tuple[int, int]]:
    """``[start, stop)`` sample ranges split where consecutive timestamps are more than ``max_gap_s`` apart."""
    if max_gap_s is None:
        return [(0, len(t_s))]
    cuts = (np.flatnonzero(np.diff(t_s) > max_gap_s) + 1).tolist()
    bounds = [0] + cuts + [len(t_s)]
    return list(zip(bounds[:-1], bounds[1:]))


def _gap_text(t_s: np.ndarray, stop: int, time_column: str) -> str:
    """Where the gap after sample ``stop - 1`` is, in words."""
    return (f"{t_s[stop] - t_s[stop - 1]:.4g} s between data rows {stop} and {stop + 1} "
            f"({time_column} {t_s[stop - 1]:.6g} s -> {t_s[stop]:.6g} s)")


def _frame_counts(t_s: np.ndarray, segs: list[tuple[int, int]], fps: float, where: str, max_gap_s) -> list[int]:
    """Output frames per segment; refuses (before allocating) more than the samples imply."""
    counts = []
    for a, b in segs:
        n = np.floor((t_s[b - 1] - t_s[a]) * fps + 1e-6) + 1
        biggest = float(np.max(np.diff(t_s[a:b]))) if b - a > 1 else 0.0
        counts.append(check_output_frames(
            n, b - a, f"{where}: resampling data rows {a + 1}-{b} ({t_s[b - 1] - t_s[a]:.4g} s) at {fps:g} FPS",
            f"the largest timestamp step there is {biggest:.4g} s (max_gap_s={max_gap_s!r}): check the timestamps, "
            "time_units, fps, or split the recording at gaps with max_gap_s",
        ))
    return counts


def _uniform(t, coords, present, conf, fps: float, n_out: int) -> tuple[np.ndarray, np.ndarray, bool]:
    """Poses and confidence on the grid ``t[0] + k / fps`` (``k < n_out``), and whether ``t`` was on it."""
    t_out = t[0] + np.arange(n_out) / fps
    if len(t) == n_out and np.allclose(t, t_out, rtol=0, atol=1e-6 / fps):
        return coords, conf, False
    poses = interpolate_uniform(t, coords, t_out)
    conf_out = interpolate_uniform(t, np.where(present, conf, np.nan), t_out)
    conf_out = np.where(np.isfinite(poses).all(axis=-1) & np.isfinite(conf_out), conf_out, 0.0)
    return poses, conf_out, True


@dataclass(frozen=True)
class _Table:
    """A read and checked table: timestamps (s), metres, presence, confidence, output rate, segments."""

    where: str
    layout: str
    t: np.ndarray
    coords: np.ndarray
    present: np.ndarray
    conf: np.ndarray
    fps: float
    segments: list[tuple[int, int]]


def _prepare(path, layout, time_column, fps, units, time_units, max_gap_s, check_units) -> _Table:
    p = Path(path)
    where = str(p)
    _check_options(where, fps, units, time_units, max_gap_s)
    try:
        lay = get_layout(layout)
    except KeyError as e:
        raise ValueError(f"load_csv({where!r}): {e.args[0]}") from None
    if not p.is_file():
        raise FileNotFoundError(f"CSV file not found: {where!r}")

    df = _read_table(p, lay, time_column)
    t = _timestamps(df, time_column, time_units, where)
    if check_units:
        _check_sample_rate(t, time_units, where)
    coords, present, conf = _coordinates(df, lay, units, where)
    if check_units:
        _check_body_size(coords, lay, units, where)
    fps = float(fps) if fps is not None else _default_fps(t, where)
    if max_gap_s is not None and len(t) > 1 and max_gap_s < float(np.median(np.diff(t))):
        raise ValueError(
            f"{where}: max_gap_s={max_gap_s:g} s is shorter than the median timestamp step "
            f"{float(np.median(np.diff(t))):.4g} s: every sample would be a segment of its own"
        )
    return _Table(where, lay.name, t, coords, present, conf, fps, _segments(t, max_gap_s))


def _sequences(tab: _Table, units: str, time_units: str, max_gap_s) -> list[MotionSequence]:
    counts = _frame_counts(tab.t, tab.segments, tab.fps, tab.where, max_gap_s)  # all checked before any is made
    out = []
    for k, ((a, b), n_out) in enumerate(zip(tab.segments, counts)):
        poses, conf, resampled = _uniform(tab.t[a:b], tab.coords[a:b], tab.present[a:b], tab.conf[a:b], tab.fps, n_out)
        meta = {"format": "csv", "t0": float(tab.t[a]), "units": units, "time_units": time_units,
                "n_samples": b - a, "resampled": resampled, "segment": k, "n_segments": len(tab.segments)}
        out.append(MotionSequence(poses=poses.astype(np.float32), fps=tab.fps, layout=tab.layout, source=tab.where,
                                  confidence=conf.astype(np.float32), meta=meta))
    return out


def load_csv_segments(
    path: str | os.PathLike,
    layout: str = "UPPER8",
    time_column: str = "timestamp",
    fps: float | None = None,
    units: str = "m",
    *,
    time_units: str = "s",
    max_gap_s: float | None = DEFAULT_MAX_GAP_S,
    check_units: bool = True,
) -> list[MotionSequence]:
    """Read a timestamped joint table as uniform-rate :class:`MotionSequence` s, one per stretch of the
    recording between gaps of more than ``max_gap_s`` seconds (metres, ``world`` frame).

    ``fps``: the output rate (default: the median sample rate ``1 / median(diff(t))`` of the whole table).
    ``units``: the unit of the coordinates, one of :data:`UNITS`; ``time_units``: the unit of the time
    column, one of :data:`TIME_UNITS`. ``max_gap_s`` (default :data:`DEFAULT_MAX_GAP_S`): a step between two
    timestamps longer than this ends a segment; ``None`` never splits (a gap becomes NaN frames).
    ``check_units``: refuse a median sample rate outside 1-1000 Hz (wrong ``time_units``) and a median bone
    length outside :data:`~hriml.data.plausibility.BONE_LENGTH_RANGE_M` (wrong ``units``).

    Segment ``k`` starts at its first timestamp, kept in seconds in ``meta["t0"]``, with ``meta["segment"]
    = k`` and ``meta["n_segments"]``; its frame ``i`` is at ``t0 + i / fps``.

    Raises ``FileNotFoundError`` for a missing file and ``ValueError`` naming the file for: a missing
    column (named), an empty table, a non-numeric cell (column and row named), missing or non-increasing
    timestamps, an implausible sample rate or body size (with the option that fixes it), a resampling to
    more than 100 frames per sample (before allocating it), a bad ``fps``/``units``/``time_units``/
    ``max_gap_s``, an unknown layout.
    """
    tab = _prepare(path, layout, time_column, fps, units, time_units, max_gap_s, check_units)
    return _sequences(tab, units, time_units, max_gap_s)


def load_csv(
    path: str | os.PathLike,
    layout: str = "UPPER8",
    time_column: str = "timestamp",
    fps: float | None = None,
    units: str = "m",
    *,
    time_units: str = "s",
    max_gap_s: float | None = DEFAULT_MAX_GAP_S,
    check_units: bool = True,
) -> MotionSequence:
    """Read a timestamped joint table as one uniform-rate :class:`MotionSequence` (metres, ``world`` frame).

    The options are :func:`load_csv_segments`'. A recording with a gap of more than ``max_gap_s`` is
    refused (``ValueError`` naming the gap and the rows around it): load it with
    :func:`load_csv_segments`, or pass ``max_gap_s=None`` to fill gaps with NaN frames. The output starts at
    the first timestamp, kept (in seconds) in ``meta["t0"]``; frame ``k`` is at ``t0 + k / fps``.
    """
    tab = _prepare(path, layout, time_column, fps, units, time_units, max_gap_s, check_units)
    if len(tab.segments) > 1:
        raise ValueError(
            f"{tab.where}: {len(tab.segments) - 1} gap(s) longer than max_gap_s={max_gap_s:g} s; the first is "
            f"{_gap_text(tab.t, tab.segments[0][1], time_column)}: load the stretches between gaps with "
            "load_csv_segments, or pass max_gap_s=None to fill gaps with NaN frames"
        )
    return _sequences(tab, units, time_units, max_gap_s)[0]


def save_csv(seq: MotionSequence, path: str | os.PathLike, with_confidence: bool = False) -> Path:
    """Write ``seq`` in :func:`load_csv`'s format, atomically; return the path.

    Timestamps are ``meta["t0"] + k / fps`` (``t0`` defaults to 0). NaN becomes an empty cell.
    ``with_confidence`` adds the ``<joint>_conf`` columns.
    """
    if not isinstance(seq, MotionSequence):
        raise ValueError(f"save_csv: expected a MotionSequence, got {type(seq).__name__}")
    p = Path(path)
    lay = get_layout(seq.layout)
    t0 = float(seq.meta.get("t0", 0.0)) if isinstance(seq.meta, dict) else 0.0
    data: dict[str, np.ndarray] = {"timestamp": t0 + seq.times}
    for k, j in enumerate(lay.joints):
        for a, axis in enumerate(_AXES):
            data[f"{j}_{axis}"] = seq.poses[:, k, a]
    if with_confidence:
        for k, j in enumerate(lay.joints):
            data[f"{j}_conf"] = seq.confidence[:, k]
    df = pd.DataFrame(data)
    atomic_write(p, lambda tmp: df.to_csv(tmp, index=False, na_rep=""))
    return p
