"""Plausibility checks the motion loaders share: body size, frame rate, output size.

A wrong unit does not make a file unreadable; it makes it silently wrong (millimetres read as metres give
bones of 300 m, millisecond timestamps read as seconds give 0.015 FPS). The loaders measure what they
read against these ranges and refuse what no human recording can be, naming the option that fixes it.

- :func:`median_arm_length`: shoulder-elbow-wrist length, checked by the BVH loader against
  :data:`ARM_LENGTH_RANGE_M` (its joint maps always give both arms).
- :func:`median_bone_length`: the median over all of a layout's bones (``Layout.bones``), checked by the
  CSV loader against :data:`BONE_LENGTH_RANGE_M`, a *unit* check rather than a body check (see there).
- :data:`FRAME_RATE_RANGE_HZ`: the sample rates a motion recording can have.
- :data:`DEFAULT_MAX_GAP_S`: where a gap in a recording's timestamps splits it into segments.
- :func:`check_output_frames`: no loader or resampler makes more than :data:`MAX_FRAMES_PER_SAMPLE` output
  frames per input frame, so that one bad timestamp or header value cannot size an allocation.
"""

from __future__ import annotations

import math

import numpy as np

from hriml.skeleton import Layout, get_layout

__all__ = [
    "ARM_LENGTH_RANGE_M",
    "check_arm_length",
    "BONE_LENGTH_RANGE_M",
    "HUMAN_BONE_RANGE_M",
    "FRAME_RATE_RANGE_HZ",
    "MAX_FRAMES_PER_SAMPLE",
    "DEFAULT_MAX_GAP_S",
    "median_arm_length",
    "median_bone_length",
    "in_range",
    "check_output_frames",
]

#: Human arm length (shoulder-elbow + elbow-wrist, metres) outside which a unit scale is called wrong.
ARM_LENGTH_RANGE_M = (0.25, 1.2)
#: A human's bones (metres): a child's neck to an adult's thigh. Used to suggest the unit that fits.
HUMAN_BONE_RANGE_M = (0.05, 0.5)
#: Median bone length (metres) outside which a length unit is called wrong: 0.04-1.0 m, room for any body
#: from a small child's (median bone ~0.12 m) to a tall adult's (~0.3 m), while a unit off by a factor 10
#: or more falls outside (mm declared as cm: a 0.12-0.3 m bone becomes 1.2-3 m; cm declared as mm: 1.2-3 cm),
#: as do inches read as metres (about 10 m). Abstract tables (tests of the resampling arithmetic) pass
#: ``check_units=False``.
BONE_LENGTH_RANGE_M = (0.04, 1.0)
#: Sample rates (Hz) of a motion recording: from a slow tracker to high-speed motion capture.
FRAME_RATE_RANGE_HZ = (1.0, 1000.0)
#: At most this many output frames per input frame/sample (resampling 10 Hz to 1000 Hz is the limit).
MAX_FRAMES_PER_SAMPLE = 100
#: Default longest step between two timestamps within one segment of a recording (seconds): a sensor
#: that loses a person for longer starts a new segment (``hriml.data.csv_loader``).
DEFAULT_MAX_GAP_S = 1.0


def in_range(value: float, bounds: tuple[float, float]) -> bool:
    """``bounds[0] <= value <= bounds[1]`` (False for NaN)."""
    return bool(bounds[0] <= value <= bounds[1])


def check_arm_length(poses: np.ndarray, layout: str | Layout, where: str, scale_text: str, fix: str) -> None:
    """Refuse ``poses`` (metres) whose median arm lies outside :data:`ARM_LENGTH_RANGE_M`: one ValueError
    ``"<where>: with <scale_text> the arms are <x> m long (shoulder-elbow-wrist), outside a human's ...: <fix>"``."""
    arm = median_arm_length(poses, layout)
    lo, hi = ARM_LENGTH_RANGE_M
    if arm is not None and not lo <= arm <= hi:
        raise ValueError(f"{where}: with {scale_text} the arms are {arm:.3g} m long (shoulder-elbow-wrist), outside "
                         f"a human's {lo}-{hi} m: {fix}")


def median_arm_length(poses: np.ndarray, layout: str | Layout) -> float | None:
    """Mean over both sides of the median shoulder-elbow-wrist length (poses' units); ``None`` when the
    layout has no arm or no frame has a complete one."""
    lay = get_layout(layout)
    lengths = []
    for side in ("r", "l"):
        try:
            s, e, w = (lay.index(f"{side}_{j}") for j in ("shoulder", "elbow", "wrist"))
        except KeyError:
            continue
        arm = np.linalg.norm(poses[:, s] - poses[:, e], axis=-1) + np.linalg.norm(poses[:, e] - poses[:, w], axis=-1)
        arm = arm[np.isfinite(arm)]
        if arm.size:
            lengths.append(float(np.median(arm)))
    return float(np.mean(lengths)) if lengths else None


def median_bone_length(poses: np.ndarray, layout: str | Layout) -> float | None:
    """Median length (poses' units) over all bones of ``layout`` in all frames of ``poses`` ``(T, J, 3)``.

    Missing joints and bones of length 0 (joints at one point: no size to measure) are left out; ``None``
    when nothing is left.
    """
    lay = get_layout(layout)
    if not lay.bones or len(poses) == 0:
        return None
    lengths = lay.bone_lengths(poses).ravel()
    lengths = lengths[np.isfinite(lengths) & (lengths > 0)]
    return float(np.median(lengths)) if lengths.size else None


def check_output_frames(n_out: float, n_in: int, what: str, hint: str) -> int:
    """``n_out`` as an int, or a ``ValueError`` (before anything is allocated) naming ``what`` when it is
    more than :data:`MAX_FRAMES_PER_SAMPLE` per input frame (``n_in``) or not finite; ``hint`` says what
    to check."""
    limit = MAX_FRAMES_PER_SAMPLE * max(int(n_in), 1)
    if not math.isfinite(n_out) or n_out > limit:
        shown = f"{n_out:.3g}" if math.isfinite(n_out) else str(n_out)
        raise ValueError(
            f"{what}: would make {shown} frames from {n_in} input frame(s), more than the "
            f"{MAX_FRAMES_PER_SAMPLE} per input frame any resampling needs; {hint}"
        )
    return int(n_out)
