"""The ETH (BIWI) and UCY pedestrian recordings: a reader and the resampling to detector rates (seed 003 on real
people).

The files (``shared/data/pedestrians/README.md``; trimmed copies in ``tests/data/pedestrians/``) hold one
whitespace-separated row per person and annotated frame: ``frame id x y`` or ``frame id x y vx vy`` (x, y in
metres on the ground plane, the scene's ``world`` frame; vx, vy in m/s), integers often written as floats
(``0.0  1.0  ...``). People are annotated at 2.5 Hz: a person's frame numbers step by 10 (6 in ETH's
``eth_biwi_eth.txt``), so a row's time is ``(frame - first frame of the file) / step / 2.5`` s. The step is
the greatest common divisor of every person's consecutive frame differences (``frame_step=`` overrides it).
In ``eth_biwi_eth.txt`` the phase of the step changes twice (frames 0 mod 6 up to 3768, then 5 mod 6 from 4163,
3 mod 6 from 8091), so sample times are not all on one 0.4 s grid; :func:`resample_trajectory` puts everyone on
one grid.

Bad input stops with one ``ValueError`` naming the file and line: a row with another number of columns than
the first (a missing column), a value that is not a number or not finite, a frame or id that is not a whole
number, a second row of the same (frame, id), a person's frame lower than its previous row's (time going
backwards; the files list each person's rows in time order), a person's frame difference that is not a
multiple of the step. One documented repair: a person with a single row cannot be interpolated and is dropped,
with a line in ``PedestrianRecording.repairs``. A person whose frames skip (a missing annotation) is kept; the
resampling leaves out the grid times inside a gap longer than ``max_gap_s``.

Resampling (:func:`resample_trajectory`): x and y are interpolated separately by the piecewise cubic Hermite
interpolant of Fritsch and Carlson (PCHIP, :class:`scipy.interpolate.PchipInterpolator`): C1 (positions and
velocities continuous), local, with no overshoot, and constant between two equal samples (set exactly there,
velocity exactly 0, against the polynomials' rounding), so a person who stands still stays exactly still (the
two ETH files repeat a position 1,535 times) instead of wobbling as a cubic spline makes it, which flips QTC
symbols. Held-out check (:func:`holdout_errors`: every other sample dropped and predicted from the rest at
1.25 Hz, a gap twice the real one): mean error 6.4 / 4.4 / 1.2 / 1.2 cm on eth / hotel / zara01 / students001
(linear 6.2 / 4.3 / 1.2 / 1.2, natural cubic spline 6.6 / 4.6 / 1.1 / 1.2, modified Akima 6.4 / 4.4 / 1.2 /
1.2): every choice is within 0.5 cm of the best; ETH's annotations are the noisy ones, UCY's much smoother.
The velocity of a resampled trajectory is the interpolant's derivative.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np
from scipy.interpolate import Akima1DInterpolator, CubicSpline, PchipInterpolator

from hriml.checks import finite_number, whole_number

__all__ = ["ANNOTATION_RATE_HZ", "LAYOUTS", "INTERPOLATIONS", "Trajectory", "PedestrianRecording", "read_eth_ucy",
           "resample_trajectory", "in_gaps", "holdout_errors"]

ANNOTATION_RATE_HZ = 2.5
LAYOUTS = {4: ("frame", "id", "x", "y"), 6: ("frame", "id", "x", "y", "vx", "vy")}
INTERPOLATIONS = ("pchip", "linear", "cubic", "makima")
DEFAULT_MAX_GAP_S = 1.2  # bridges up to two missing annotations at 2.5 Hz


@dataclass(frozen=True)
class Trajectory:
    """One person's 2D path in the scene's ``world`` frame.

    ``t``: ``(T,)`` strictly increasing seconds since the recording's first frame; ``xy``: ``(T, 2)`` metres;
    ``velocity``: ``(T, 2)`` m/s (the file's vx, vy; a resampled trajectory's interpolant derivative; ``None``
    for a 4-column file); ``frames`` and ``lines``: the file's frame numbers and 1-based line numbers of the
    samples (``None`` once resampled).
    """

    person: int
    t: np.ndarray
    xy: np.ndarray
    velocity: np.ndarray | None = None
    frames: np.ndarray | None = None
    lines: np.ndarray | None = None

    def __len__(self) -> int:
        return int(self.t.shape[0])


@dataclass
class PedestrianRecording:
    """A read file: every person's :class:`Trajectory` by id, and how times were made.

    ``scene`` is the file's stem; ``layout`` the column names; a row's time is
    ``(frame - first_frame) / frame_step / annotation_rate_hz``; ``repairs`` lists what was changed (dropped
    one-sample people), one line each.
    """

    path: str
    scene: str
    layout: tuple[str, ...]
    frame_step: int
    first_frame: int
    annotation_rate_hz: float
    trajectories: dict[int, Trajectory]
    repairs: list[str] = field(default_factory=list)

    def resampled(self, rate_hz: float, method: str = "pchip",
                  max_gap_s: float = DEFAULT_MAX_GAP_S) -> dict[int, Trajectory]:
        """Every person resampled onto the common grid ``k / rate_hz`` (:func:`resample_trajectory`)."""
        return {p: resample_trajectory(tr, rate_hz, method, max_gap_s) for p, tr in self.trajectories.items()}


def read_eth_ucy(path, frame_step: int | None = None,
                 annotation_rate_hz: float = ANNOTATION_RATE_HZ) -> PedestrianRecording:
    """Read an ETH / UCY trajectory file (module docstring: layouts, times, errors, the one repair)."""
    path = Path(path)
    where = str(path)
    rate = finite_number(f"{where}: annotation_rate_hz", annotation_rate_hz, 0.0, strict=True)
    rows, lines, layout = _parse_rows(path)
    people = _group_people(where, rows, lines)
    step = _frame_step(where, people, rows, lines, frame_step)
    first = int(rows[:, 0].min())
    repairs: list[str] = []
    trajectories = {}
    for pid, idx in people.items():
        if idx.size < 2:
            repairs.append(f"{where}:{int(lines[idx[0]])}: person {pid} has a single sample; dropped")
            continue
        trajectories[pid] = _trajectory(pid, rows[idx], lines[idx], first, step, rate)
    return PedestrianRecording(path=where, scene=path.stem, layout=layout, frame_step=step, first_frame=first,
                               annotation_rate_hz=rate, trajectories=trajectories, repairs=repairs)


def _parse_rows(path: Path) -> tuple[np.ndarray, np.ndarray, tuple[str, ...]]:
    """Numeric rows ``(N, C)``, their 1-based line numbers ``(N,)`` and the layout; blank and ``#`` lines skipped."""
    try:
        text = path.read_text()
    except (OSError, UnicodeDecodeError) as e:
        raise ValueError(f"{path}: not a readable text file ({e})") from None
    rows, lines = [], []
    n_cols = None
    for number, line in enumerate(text.splitlines(), start=1):
        tokens = line.split()
        if not tokens or tokens[0].startswith("#"):
            continue
        n_cols = _check_columns(path, number, tokens, n_cols)
        rows.append(_numbers(path, number, tokens))
        lines.append(number)
    if not rows:
        raise ValueError(f"{path}: no data rows (expected 'frame id x y [vx vy]' per line)")
    return np.array(rows), np.array(lines, dtype=np.int64), LAYOUTS[n_cols]


def _check_columns(path: Path, number: int, tokens: list[str], n_cols: int | None) -> int:
    if n_cols is None and len(tokens) not in LAYOUTS:
        raise ValueError(f"{path}:{number}: expected 4 columns (frame id x y) or 6 (frame id x y vx vy), "
                         f"got {len(tokens)}")
    if n_cols is not None and len(tokens) != n_cols:
        raise ValueError(f"{path}:{number}: expected {n_cols} columns like the first row ({' '.join(LAYOUTS[n_cols])}),"
                         f" got {len(tokens)}")
    return len(tokens)


def _numbers(path: Path, number: int, tokens: list[str]) -> list[float]:
    names = LAYOUTS[len(tokens)]
    out = []
    for name, tok in zip(names, tokens):
        try:
            v = float(tok)
        except ValueError:
            raise ValueError(f"{path}:{number}: column {name!r} is not a number: {tok!r}") from None
        if not math.isfinite(v):
            raise ValueError(f"{path}:{number}: column {name!r} is not finite: {tok!r}")
        if name in ("frame", "id") and v != round(v):
            raise ValueError(f"{path}:{number}: column {name!r} must be a whole number, got {tok!r}")
        out.append(v)
    return out


def _group_people(where: str, rows: np.ndarray, lines: np.ndarray) -> dict[int, np.ndarray]:
    """Row indices per person in file order; a repeated (frame, id) or a frame going backwards is an error."""
    order: dict[int, list[int]] = {}
    for i, pid in enumerate(rows[:, 1].astype(np.int64).tolist()):
        order.setdefault(pid, []).append(i)
    people = {}
    for pid, idx_list in order.items():
        idx = np.array(idx_list)
        d = np.diff(rows[idx, 0])
        bad = np.flatnonzero(d <= 0)
        if bad.size:
            i, j = idx[bad[0]], idx[bad[0] + 1]
            what = "repeats" if d[bad[0]] == 0 else "goes back before"
            raise ValueError(f"{where}:{int(lines[j])}: person {pid} at frame {rows[j, 0]:g} {what} frame "
                             f"{rows[i, 0]:g} of line {int(lines[i])} (each (frame, id) once, in time order)")
        people[pid] = idx
    return people


def _frame_step(where: str, people: dict[int, np.ndarray], rows: np.ndarray, lines: np.ndarray,
                frame_step) -> int:
    """The frame step: ``frame_step`` if given, else the gcd of all consecutive frame differences of a person."""
    diffs = [np.diff(rows[idx, 0]).astype(np.int64) for idx in people.values() if idx.size > 1]
    if not diffs:
        raise ValueError(f"{where}: no person has two samples; the frame step and the times cannot be found")
    if frame_step is None:
        return int(np.gcd.reduce(np.concatenate(diffs)))
    frame_step = whole_number(f"{where}: frame_step", frame_step, 1)
    for idx, d in zip((i for i in people.values() if i.size > 1), diffs):
        off = np.flatnonzero(d % frame_step)
        if off.size:
            j = idx[off[0] + 1]
            raise ValueError(f"{where}:{int(lines[j])}: frame {rows[j, 0]:g} is {int(d[off[0]])} frames after the "
                             f"person's previous one, not a multiple of frame_step={frame_step}")
    return int(frame_step)


def _trajectory(pid: int, rows: np.ndarray, lines: np.ndarray, first: int, step: int, rate: float) -> Trajectory:
    frames = rows[:, 0].astype(np.int64)
    t = (frames - first) / step / rate
    velocity = rows[:, 4:6].copy() if rows.shape[1] == 6 else None
    return Trajectory(person=pid, t=t, xy=rows[:, 2:4].copy(), velocity=velocity, frames=frames, lines=lines)


# ---------------------------------------------------------------------------------------------------------
# Resampling
# ---------------------------------------------------------------------------------------------------------


def _interpolant(method: str, t: np.ndarray, xy: np.ndarray):
    """A callable ``f(times) -> (N, 2)`` with ``f.derivative()``, through the samples."""
    if t.shape[0] == 2 or method == "linear":
        return _Linear(t, xy)
    if method == "pchip":
        return PchipInterpolator(t, xy, axis=0)
    if method == "cubic":
        return CubicSpline(t, xy, axis=0, bc_type="natural")
    return Akima1DInterpolator(t, xy, axis=0, method="makima")


class _Linear:
    """Piecewise-linear interpolation with the segment slopes as derivative (the value at a sample: the next)."""

    def __init__(self, t: np.ndarray, xy: np.ndarray):
        self.t, self.xy = t, xy

    def __call__(self, q: np.ndarray) -> np.ndarray:
        return np.column_stack([np.interp(q, self.t, self.xy[:, 0]), np.interp(q, self.t, self.xy[:, 1])])

    def derivative(self):
        slopes = np.diff(self.xy, axis=0) / np.diff(self.t)[:, None]
        t = self.t

        def f(q):
            i = np.clip(np.searchsorted(t, q, side="right") - 1, 0, len(t) - 2)
            return slopes[i]
        return f


def resample_trajectory(traj: Trajectory, rate_hz: float, method: str = "pchip",
                        max_gap_s: float = DEFAULT_MAX_GAP_S) -> Trajectory:
    """``traj`` at the grid times ``k / rate_hz`` (``k`` whole) inside its first and last sample.

    The grid is anchored at the recording's first frame (t = 0), so every person of a recording shares it.
    ``method``: ``"pchip"`` (default, module docstring), ``"linear"``, ``"cubic"`` (natural cubic spline) or
    ``"makima"`` (modified Akima); a two-sample trajectory is linear. Grid times inside a gap between samples
    longer than ``max_gap_s`` are left out (the result's times are then not evenly spaced).
    """
    rate = finite_number(f"resample_trajectory(person {traj.person}): rate_hz", rate_hz, 0.0, strict=True)
    max_gap = finite_number(f"resample_trajectory(person {traj.person}): max_gap_s", max_gap_s, 0.0, strict=True)
    if method not in INTERPOLATIONS:
        raise ValueError(f"resample_trajectory: method must be one of {INTERPOLATIONS}, got {method!r}")
    if len(traj) < 2:
        raise ValueError(f"resample_trajectory: person {traj.person} needs at least 2 samples, got {len(traj)}")
    k0 = math.ceil(traj.t[0] * rate - 1e-6)
    k1 = math.floor(traj.t[-1] * rate + 1e-6)
    grid = np.arange(k0, k1 + 1) / rate
    grid = grid[~in_gaps(traj.t, grid, max_gap)]
    f = _interpolant(method, traj.t, traj.xy)
    q = np.clip(grid, traj.t[0], traj.t[-1])  # a grid time within 1e-6 / rate of an end sample
    xy, velocity = f(q), f.derivative()(q)
    if method in ("pchip", "linear"):
        _hold_still(traj, q, xy, velocity)
    return replace(traj, t=grid, xy=xy, velocity=velocity, frames=None, lines=None)


def _hold_still(traj: Trajectory, q: np.ndarray, xy: np.ndarray, velocity: np.ndarray) -> None:
    """Where a coordinate repeats between two samples, PCHIP and linear interpolation are constant there; set
    it to the sample value and its velocity to 0 exactly (the polynomials leave ~1e-16 at the segment ends,
    which a QTC quantisation threshold of 0 would count as motion)."""
    for i, c in np.argwhere(traj.xy[1:] == traj.xy[:-1]).tolist():
        at = (q >= traj.t[i] - 1e-9) & (q <= traj.t[i + 1] + 1e-9)
        xy[at, c] = traj.xy[i, c]
        velocity[at, c] = 0.0


def in_gaps(t: np.ndarray, grid: np.ndarray, max_gap_s: float) -> np.ndarray:
    """Which ``grid`` times lie strictly inside an interval between samples ``t`` longer than ``max_gap_s``."""
    long = np.flatnonzero(np.diff(t) > max_gap_s + 1e-9)
    out = np.zeros(grid.shape, dtype=bool)
    for i in long:
        out |= (grid > t[i] + 1e-9) & (grid < t[i + 1] - 1e-9)
    return out


def holdout_errors(recording: PedestrianRecording, method: str = "pchip", min_samples: int = 5) -> np.ndarray:
    """Errors (m) at held-out annotated samples: for every person with at least ``min_samples`` samples, the
    even-numbered samples are kept, the odd-numbered interior ones predicted from them by ``method``."""
    if method not in INTERPOLATIONS:
        raise ValueError(f"holdout_errors: method must be one of {INTERPOLATIONS}, got {method!r}")
    errors = []
    for tr in recording.trajectories.values():
        if len(tr) < max(min_samples, 3):
            continue
        keep, held = np.arange(0, len(tr), 2), np.arange(1, len(tr) - 1, 2)
        f = _interpolant(method, tr.t[keep], tr.xy[keep])
        errors.append(np.linalg.norm(f(tr.t[held]) - tr.xy[held], axis=1))
    return np.concatenate(errors) if errors else np.zeros(0)
