"""Argument checks shared across hriml: one clear ``ValueError`` naming the argument and what was expected."""

from __future__ import annotations

import math

import numpy as np

__all__ = ["NonFiniteError", "finite_number", "whole_number", "points3"]


class NonFiniteError(ValueError):
    """A model or computation produced NaN or infinity where a number was due: a diverged run, corrupt
    weights, an overflow. Never a score: the caller stops (a sweep objective turns it into ``+inf``)."""


def finite_number(what: str, value, low: float | None = None, strict: bool = False) -> float:
    """``float(value)`` if it is finite (and ``> low`` with ``strict``, ``>= low`` without), else ValueError.

    The message reads ``"<what> must be a finite number > 0, got <value>"``; ``what`` names the argument,
    with its owner where that helps (``"OnlinePredictor: max_gap_s"``).
    """
    try:
        v = float(value)
    except (TypeError, ValueError):
        v = float("nan")
    if not math.isfinite(v) or (low is not None and (v <= low if strict else v < low)):
        bound = "" if low is None else f" {'>' if strict else '>='} {low:g}"
        raise ValueError(f"{what} must be a finite number{bound}, got {value!r}")
    return v


def whole_number(what: str, value, low: int) -> int:
    """``int(value)`` if it is a finite whole number ``>= low`` (not a bool, a string or None), else one
    ValueError ``"<what> must be a whole number >= <low>, got <value>"``."""
    ok = isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)
    if not ok or int(value) != value or value < low:
        raise ValueError(f"{what} must be a whole number >= {low}, got {value!r}")
    return int(value)


def points3(what: str, value, min_count: int = 1, meaning: str = "positions in metres") -> np.ndarray:
    """``value`` as a float64 ``(N, 3)`` array with ``N >= min_count`` finite rows, else one ValueError."""
    try:
        p = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as e:
        raise ValueError(f"{what}: expected a numeric array (N, 3) of {meaning} ({e})") from None
    if p.ndim != 2 or p.shape[1] != 3 or p.shape[0] < min_count:
        raise ValueError(f"{what}: expected shape (N, 3) with N >= {min_count} ({meaning}), got {p.shape}")
    if not np.isfinite(p).all():
        i = int(np.argwhere(~np.isfinite(p).all(axis=1))[0, 0])
        raise ValueError(f"{what}: point {i} is not finite ({p[i].tolist()})")
    return p
