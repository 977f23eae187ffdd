"""Timestamped joint tables (CSV) <-> :class:`~hriml.data.sequence.MotionSequence`.

Format: one row per sample; a time column (seconds, default ``timestamp``) and, for every joint of the
layout, the columns ``<joint>_x, <joint>_y, <joint>_z`` with hriml joint names (``r_wrist_x``, ...), in
the ``world`` frame (z up). Optional ``<joint>_conf`` columns carry a confidence in [0, 1]. Other
columns are ignored. An empty cell (or ``NaN``) is a missing value: the joint is NaN in that sample, with
confidence 0.

Uneven timestamps (a sensor's jitter, dropped samples) are resampled by linear interpolation onto the
uniform grid ``t0 + k / fps`` that spans the recording, at ``fps`` (default: the median sample rate). An
output frame whose two neighbouring samples are not both present is NaN (confidence 0), so a gap is
never bridged silently; a frame that falls on a sample takes that sample as it is.

``save_csv`` writes the same format atomically (a temporary file in the target folder, then
``os.replace``), so a crash never leaves a half-written table under the target name.
"""

from __future__ import annotations

import numbers
import os
import tempfile
from pathlib import Path

import numpy as np
import pandas as pd

from hriml.data.sequence import MotionSequence
from hriml.skeleton import get_layout

__all__ = ["UNITS", "load_csv", "save_csv", "interpolate_uniform"]

#: Metres per unit for the ``units`` argument.
UNITS = {"m": 1.0, "cm": 0.01, "mm": 0.001, "in": 0.0254}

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


def load_csv(
    path: str | os.PathLike,
    layout: str = "UPPER8",
    time_column: str = "timestamp",
    fps: float | None = None,
    units: str = "m",
) -> MotionSequence:
    """Read a timestamped joint table as a uniform-rate :class:`MotionSequence` (metres, ``world`` frame).

    ``fps``: the output rate (default: the median sample rate ``1 / median(diff(t))``). ``units``: the
    unit of the coordinates, one of :data:`UNITS`. The output starts at the first timestamp, which is kept
    in ``meta["t0"]``; frame ``k`` is at ``t0 + k / fps``.

    Raises ``FileNotFoundError`` for a missing file and ``ValueError`` naming the file for: a missing
    column (named), an empty table, a non-numeric cell (column and row named), missing or non-increasing
    timestamps, a bad ``fps`` or ``units``, an unknown layout.
    """
    p = Path(path)
    where = str(p)
    if units not in UNITS:
        raise ValueError(f"load_csv({where!r}): units must be one of {sorted(UNITS)}, got {units!r}")
    if fps is not None and not (
        isinstance(fps, numbers.Real) and not isinstance(fps, bool) and 0 < float(fps) < float("inf")
    ):
        raise ValueError(f"load_csv({where!r}): fps must be a positive number, got {fps!r}")
    try:
        lay = get_layout(layout)
    except KeyError as e:
        raise ValueError(f"load_csv({where!r}): {e.args[0]}") from None
    if not p.is_file():
        raise FileNotFoundError(f"CSV file not found: {where!r}")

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

    if fps is None:
        if len(t) < 2:
            raise ValueError(f"{where}: one sample gives no frame rate; pass fps=")
        fps = 1.0 / float(np.median(dt))
        if round(fps) > 0 and abs(round(fps) - fps) < 1e-6 * fps:  # timestamps printed with finite digits
            fps = float(round(fps))
    fps = float(fps)
    n_out = int(np.floor((t[-1] - t[0]) * fps + 1e-6)) + 1
    t_out = t[0] + np.arange(n_out) / fps
    uniform = len(t) == n_out and np.allclose(t, t_out, rtol=0, atol=1e-6 / fps)
    if uniform:
        poses, conf_out = coords, conf
    else:
        poses = interpolate_uniform(t, coords, t_out)
        conf_nan = np.where(present, conf, np.nan)
        conf_out = interpolate_uniform(t, conf_nan, t_out)
        conf_out = np.where(np.isfinite(poses).all(axis=-1) & np.isfinite(conf_out), conf_out, 0.0)

    return MotionSequence(
        poses=poses.astype(np.float32),
        fps=fps,
        layout=lay.name,
        source=where,
        confidence=conf_out.astype(np.float32),
        meta={"format": "csv", "t0": float(t[0]), "units": units, "n_samples": int(len(t)), "resampled": not uniform},
    )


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
    p.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{p.name}.", suffix=".tmp", dir=p.parent)
    try:
        with os.fdopen(fd, "w", newline="") as f:
            df.to_csv(f, index=False, na_rep="")
            f.flush()
            os.fsync(f.fileno())
        os.chmod(tmp, 0o644)  # mkstemp makes it owner-only
        os.replace(tmp, p)
    except BaseException:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        raise
    return p
