"""Online prediction on a live sensor stream: uneven frames in, poses at requested lead times out.

The seed's thermal pipeline (``../shared/seeds/000_2725329fa82151fe.txt`` §II) delivers upper-body joints
at 13-15 FPS, unevenly and with the lag of running OpenPose on thermal images; §V sends the hand position
predicted 0.3 s ahead to the robot. :class:`OnlinePredictor` sits between the two: ``push`` one sensor
frame at a time with its own timestamp, ``predict_at([0.3])`` whenever the robot asks. It wraps any
``Predictor`` (``predict(past (t_in, J, 3)) -> future (t_out, J, 3)``, future frame k (1-based) k / fps
seconds after the last input frame; ``hriml.runtime.predictor``).

Stated policy (defaults in brackets; ``fps``, ``t_in``, ``t_out`` come from the predictor, 15 FPS in the seed):

Timestamps
    Seconds on one monotonic clock, the frame's *capture* time (not its arrival time), the same clock
    as ``clock`` / ``now``. A frame whose timestamp is not later than the newest buffered frame is dropped
    and counted (``n_out_of_order``, ``n_duplicate``; a duplicate keeps the first frame); a non-finite
    timestamp is refused with ``ValueError``, and so is one so large that float64 cannot resolve the model's
    frames there (its spacing ``math.ulp(t)`` above 1/1000 of a frame period: from 2**39 s, about 5.5e11 s,
    at 15 FPS; at t ~ 1e18 s consecutive frames would collapse into one time). Storing times relative to the
    first one would not help: the caller's float has already lost the difference, so the caller must pass
    seconds since a start time (``time.monotonic()``, or epoch times minus the session's start). A frame with
    no valid joint is counted (``n_empty``) and not buffered: the stream is then as stale as if that frame had
    not come.
Missing joints
    A joint is missing when any of its coordinates is NaN/inf or its confidence is <= 0 (its values are
    then ignored, so a "silent zero" with confidence 0 is harmless).
Buffer
    A fixed ring of raw frames (numpy arrays and a head index, nothing grows), sized to hold the history
    one window needs, ``(t_in - 1) / fps + max(max_gap_s, max_missing_joint_s)`` seconds, at up to
    ``max_rate_hz`` [4 x fps = 60 Hz] frames per second, plus 2. A stream faster than ``max_rate_hz`` is
    not refused frame by frame; the window then cannot reach back far enough and ``predict_at`` says so.
    The numbers that size it are bounded, so no setting allocates without limit: ``max_rate_hz`` at most
    ``MAX_RATE_HZ`` (1000 Hz; a model's ``fps`` too), ``max_gap_s`` and ``max_missing_joint_s`` at most the
    longer of ``MIN_GAP_LIMIT_S`` (1 s) and the model's input window ``t_in / fps``; the buffer then holds at
    most ``1000 x (2 t_in / fps + 1) + 3`` frames. Outside these ranges: ``ValueError`` naming the argument.
Grid
    The model's input is built on its own grid: ``t_in`` times exactly ``1 / fps`` apart (66.7 ms at
    15 FPS), the last one *at the newest frame's timestamp* ``t_last``, so the last input frame is that
    frame itself. Each grid time takes the raw frames that bracket it.
Gaps
    The raw frames bracketing a grid time must be at most ``max_gap_s`` [0.25 s, about three missed frames
    at 13-15 FPS] apart; the value is then linear interpolation between them (``fill="linear"``) or the
    earlier one (``fill="hold"``). A longer gap inside the window refuses the window (:class:`GapError`,
    giving the gap's length, where it lies and the limit). A grid time earlier than the oldest frame means
    too little history: :class:`NotReadyError` (``ready()`` is False).
Missing joints in a window
    Each joint is filled from its own valid samples: with ``"linear"`` its valid samples before and after
    the grid time must be at most ``max_missing_joint_s`` [0.25 s] apart; with ``"hold"`` its last valid
    sample must be at most ``max_missing_joint_s`` older than the grid time. Otherwise :class:`GapError`
    naming the joint. With ``"linear"`` a joint missing in the newest frame has no later sample and is
    refused until it comes back; ``"hold"`` holds it. ``fill="linear_hold"`` is ``"linear"`` inside the window
    and ``"hold"`` at its newest edge: frames and joints are interpolated where a later sample exists, and a
    joint missing in the newest frames is held from its last valid sample for up to ``max_missing_joint_s``
    (what a live robot wants: a wrist lost for one frame neither stops the stream nor smears the frame grid).
Staleness and latency compensation
    ``now`` defaults to ``clock()`` when a clock is given, else to ``t_last`` (then staleness cannot be
    judged: pass a clock, e.g. ``time.monotonic``, on a robot). ``predict_at`` refuses (:class:`StaleDataError`)
    when ``now - t_last > max_age_s`` [0.2 s]: it never returns a prediction built on older data. The
    forecast is anchored at ``t_last``, so a lead of L seconds after ``now`` is the horizon
    ``h = (now - t_last) + L`` after the newest frame; this is the lag compensation the seed relies on.
    Poses at horizons between model frames (k / fps, k = 0 .. t_out, frame 0 being the newest input frame)
    are interpolated linearly; ``h > t_out / fps`` (1 s for 15 frames at 15 FPS) is refused with
    ``ValueError``, as are negative or non-finite lead times and a ``now`` earlier than ``t_last``.
Bad input
    A pose not shaped ``(J, 3)`` for the predictor's layout, a confidence not shaped ``(J,)``, a non-finite
    or unresolvably large timestamp, a predictor not satisfying the protocol, bad settings: one ``ValueError``
    each. A forecast with NaN/inf (a diverged or corrupt model) is refused with
    :class:`~hriml.runtime.predictor.NonFiniteOutputError` (:func:`~hriml.runtime.predictor.check_finite_output`,
    shared with the predictors).
Cost
    ``push`` is O(J). The grid window and the model's forecast are built once per new frame (O(buffer x J),
    the buffer being proportional to ``t_in``) and reused by every ``predict_at`` until the next frame;
    ``predict_at`` itself is O(len(lead_times) x J).

Comparisons of times use a tolerance of 1 ns (more for timestamps so large that 1 ns is below float64
resolution), so a gap or an age exactly at its limit is accepted.

Written here (plain bookkeeping on numpy arrays; no library does this for a pose stream).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from hriml.checks import finite_number
from hriml.runtime.predictor import check_finite_output
from hriml.skeleton import get_layout

__all__ = [
    "OnlinePredictor",
    "StreamError",
    "NotReadyError",
    "GapError",
    "StaleDataError",
    "StreamStatus",
    "MAX_RATE_HZ",
    "MIN_GAP_LIMIT_S",
]

# the predictor attributes the online predictor uses (``backend`` and ``name`` are read when present)
_REQUIRED = ("predict", "layout", "n_joints", "fps", "t_in", "t_out")
# a grid frame counts as "filled" when its bracketing raw frames are more than this many model frame
# intervals apart (at least one frame missed at the model's rate); diagnostics only
_FILLED_GAP_FRAMES = 1.5
_FILLS = ("linear", "hold", "linear_hold")
# the highest frame rate buffered (and the highest model fps): no pose sensor streams faster
MAX_RATE_HZ = 1000.0
# max_gap_s and max_missing_joint_s may be up to the longer of this and the model's input window t_in / fps
MIN_GAP_LIMIT_S = 1.0
# a timestamp must resolve this fraction of a model frame period: math.ulp(t) <= it / fps
_TIME_RESOLUTION = 1e-3


class StreamError(RuntimeError):
    """The buffered stream cannot give a model input within the stated limits (base class)."""


class NotReadyError(StreamError):
    """No frame yet, or the buffered history is shorter than the model's input window."""


class GapError(StreamError):
    """A gap between frames, or a joint missing for longer than the limit, inside the input window."""


class StaleDataError(StreamError):
    """The newest frame is older than ``max_age_s`` relative to ``now``."""


@dataclass(frozen=True)
class StreamStatus:
    """Diagnostics of an :class:`OnlinePredictor` (times in seconds on the stream's clock).

    The window fields describe the grid window of the newest frame (None when none was built):
    ``n_filled_frames`` grid frames bridged a gap of more than 1.5 model frame intervals,
    ``grid_fill_ratio`` = ``n_filled_frames / t_in``, ``n_filled_joints`` (grid frame, joint) values were
    filled from the joint's own samples because it was missing in a bracketing frame, ``max_gap_s`` is the
    longest bracketing gap in the window. ``window_error`` says why no window could be built.
    """

    last_frame_time: float | None
    n_buffered: int
    capacity: int
    n_accepted: int
    n_out_of_order: int
    n_duplicate: int
    n_empty: int
    n_evicted: int
    n_predictions: int
    n_refused: int
    window_ok: bool | None
    window_error: str | None
    grid_fill_ratio: float | None
    n_filled_frames: int | None
    n_filled_joints: int | None
    max_gap_s: float | None


@dataclass(frozen=True)
class _Window:
    times: np.ndarray  # (t_in,) grid times, float64
    poses: np.ndarray  # (t_in, J, 3) float32
    n_filled_frames: int
    n_filled_joints: int
    max_gap_s: float


def _check_predictor(predictor):
    missing = [a for a in _REQUIRED if not hasattr(predictor, a)]
    if missing or not callable(getattr(predictor, "predict", None)):
        raise ValueError(
            f"OnlinePredictor: {type(predictor).__name__} does not satisfy the Predictor protocol: "
            f"missing {missing or ['a callable predict']}; expected attributes {list(_REQUIRED)} with "
            "predict(past (t_in, J, 3)) -> (t_out, J, 3)"
        )
    try:
        layout = get_layout(predictor.layout)
    except KeyError as e:
        raise ValueError(f"OnlinePredictor: predictor layout: {e.args[0]}") from None
    fps, t_in, t_out, n_joints = predictor.fps, predictor.t_in, predictor.t_out, predictor.n_joints
    try:
        fps = float(fps)
    except (TypeError, ValueError):
        fps = float("nan")
    if not (math.isfinite(fps) and 0 < fps <= MAX_RATE_HZ):
        raise ValueError(f"OnlinePredictor: predictor.fps must be a finite number in (0, {MAX_RATE_HZ:g}] FPS, "
                         f"got {predictor.fps!r}")
    for name, value in (("t_in", t_in), ("t_out", t_out), ("n_joints", n_joints)):
        if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 1:
            raise ValueError(f"OnlinePredictor: predictor.{name} must be an integer >= 1, got {value!r}")
    if int(n_joints) != layout.n_joints:
        raise ValueError(
            f"OnlinePredictor: predictor.n_joints = {n_joints} but layout {layout.name} has {layout.n_joints} joints"
        )
    return layout, fps, int(t_in), int(t_out)


def _positive(name: str, value, allow_zero: bool = False) -> float:
    return finite_number(f"OnlinePredictor: {name}", value, 0.0, strict=not allow_zero)


def _bounded(name: str, value, high: float, unit: str, why: str, allow_zero: bool = False) -> float:
    """``_positive`` and at most ``high``; the error names the argument, its value and the allowed range."""
    v = _positive(name, value, allow_zero)
    if v > high:
        low = "[0" if allow_zero else "(0"
        raise ValueError(f"OnlinePredictor: {name} must be in {low}, {high:g}] {unit} ({why}), got {value!r}")
    return v


class OnlinePredictor:
    """A :class:`Predictor` fed frame by frame from a live stream; see the module docstring for the policy.

    Parameters
    ----------
    predictor:
        Anything with ``predict``, ``layout``, ``n_joints``, ``fps``, ``t_in``, ``t_out``.
    max_gap_s:
        Longest gap between raw frames that a grid time may fall into (bridged by ``fill``).
    max_age_s:
        Oldest the newest frame may be, relative to ``now``, for a prediction to be returned.
    fill:
        ``"linear"`` (interpolate between bracketing samples), ``"hold"`` (last sample) or ``"linear_hold"``
        (linear, but a joint missing at the newest edge is held).
    max_missing_joint_s:
        Longest a single joint may be missing (NaN / confidence 0) and still be filled.
    clock:
        Callable returning the current time in seconds on the timestamps' clock (e.g. ``time.monotonic``);
        ``now`` defaults to it.
    max_rate_hz:
        Highest frame rate the ring buffer is sized for; default ``4 * predictor.fps`` (capped at
        :data:`MAX_RATE_HZ`, 1000 Hz, the largest value allowed).

    ``max_gap_s`` and ``max_missing_joint_s`` are at most the longer of :data:`MIN_GAP_LIMIT_S` (1 s) and the
    model's input window ``t_in / fps``: they size the ring buffer too.

    Poses are in the predictor's coordinate frame (whatever frame the sensor gives, e.g. ``camera`` or
    ``robot_base``, metres); nothing here changes frames.
    """

    def __init__(self, predictor, max_gap_s: float = 0.25, max_age_s: float = 0.2, fill: str = "linear",
                 max_missing_joint_s: float = 0.25, clock=None, max_rate_hz: float | None = None):
        self.layout, self.fps, self.t_in, self.t_out = _check_predictor(predictor)
        self.predictor = predictor
        self.n_joints = self.layout.n_joints
        gap_limit = max(MIN_GAP_LIMIT_S, self.t_in / self.fps)
        why = (f"the longer of {MIN_GAP_LIMIT_S:g} s and the model's input window, {self.t_in} frames at "
               f"{self.fps:g} FPS; it sizes the ring buffer")
        self.max_gap_s = _bounded("max_gap_s", max_gap_s, gap_limit, "s", why)
        self.max_age_s = _positive("max_age_s", max_age_s, allow_zero=True)
        self.max_missing_joint_s = _bounded("max_missing_joint_s", max_missing_joint_s, gap_limit, "s", why,
                                            allow_zero=True)
        if fill not in _FILLS:
            raise ValueError(f"OnlinePredictor: fill must be one of {list(_FILLS)}, got {fill!r}")
        self.fill = fill
        if clock is not None and not callable(clock):
            raise ValueError(f"OnlinePredictor: clock must be a callable returning seconds, got {clock!r}")
        self.clock = clock
        rate = min(4.0 * self.fps, MAX_RATE_HZ) if max_rate_hz is None else max_rate_hz
        self.max_rate_hz = _bounded("max_rate_hz", rate, MAX_RATE_HZ, "Hz",
                                    "no pose sensor streams faster; it sizes the ring buffer")
        self._max_time_ulp = _TIME_RESOLUTION / self.fps
        self.history_s = (self.t_in - 1) / self.fps + max(self.max_gap_s, self.max_missing_joint_s)
        self.horizon_s = self.t_out / self.fps
        self.capacity = int(math.ceil(self.history_s * self.max_rate_hz)) + 2
        J = self.n_joints
        self._t = np.zeros(self.capacity, dtype=np.float64)
        self._x = np.zeros((self.capacity, J, 3), dtype=np.float64)
        self._valid = np.zeros((self.capacity, J), dtype=bool)
        self.reset()

    # ------------------------------------------------------------------------------------------------
    def reset(self) -> None:
        """Forget every frame, cached window and counter (as if newly built; the buffer is reused)."""
        self._head = 0  # next write position
        self._n = 0  # frames held
        self._t_last: float | None = None
        self._serial = 0  # accepted frames; keys the cache
        self._cache_serial = -1
        self._cache_window: _Window | None = None
        self._cache_error: StreamError | None = None
        self._cache_future: np.ndarray | None = None
        self._counts = dict(n_out_of_order=0, n_duplicate=0, n_empty=0, n_evicted=0, n_predictions=0, n_refused=0)

    def push(self, t: float, pose, confidence=None) -> None:
        """Add one sensor frame: ``pose`` ``(J, 3)`` (metres) captured at time ``t`` (seconds, monotonic).

        NaN/inf coordinates or ``confidence[j] <= 0`` mark joint j missing. Out-of-order and duplicate
        timestamps are dropped and counted, never raised; a non-finite timestamp, or one too large for float64
        to resolve the model's frames (see the module docstring), is a ``ValueError``.
        """
        try:
            t = float(t)
        except (TypeError, ValueError):
            raise ValueError(f"OnlinePredictor.push: timestamp must be a number of seconds, got {t!r}") from None
        if not math.isfinite(t):
            raise ValueError(f"OnlinePredictor.push: timestamp must be finite, got {t!r}")
        if math.ulp(t) > self._max_time_ulp:
            raise ValueError(
                f"OnlinePredictor.push: timestamp t={t!r} s is too large to resolve frames at {self.fps:g} FPS "
                f"(float64 steps of {math.ulp(t):.3g} s there; at most {self._max_time_ulp:.3g} s, 1/1000 of a "
                "frame, is needed): pass seconds since a start time (subtract the session's start, or use "
                "time.monotonic())"
            )
        J = self.n_joints
        arr = np.asarray(pose)
        if arr.shape != (J, 3) or not (np.issubdtype(arr.dtype, np.number) or arr.dtype == bool):
            raise ValueError(
                f"OnlinePredictor.push: pose must be a numeric array shaped ({J}, 3) for layout {self.layout.name}, "
                f"got shape {arr.shape} dtype {arr.dtype}"
            )
        arr = arr.astype(np.float64)
        valid = np.isfinite(arr).all(axis=1)
        if confidence is not None:
            conf = np.asarray(confidence)
            if conf.shape != (J,) or not np.issubdtype(conf.dtype, np.number):
                raise ValueError(
                    f"OnlinePredictor.push: confidence must be a numeric array shaped ({J},) for layout "
                    f"{self.layout.name}, got shape {conf.shape} dtype {conf.dtype}"
                )
            valid &= np.nan_to_num(conf.astype(np.float64), nan=0.0) > 0
        if self._t_last is not None and t <= self._t_last:
            self._counts["n_duplicate" if t == self._t_last else "n_out_of_order"] += 1
            return
        if not valid.any():
            self._counts["n_empty"] += 1
            return
        h = self._head
        self._t[h] = t
        self._x[h] = np.where(valid[:, None], arr, np.nan)
        self._valid[h] = valid
        self._head = (h + 1) % self.capacity
        if self._n == self.capacity:
            self._counts["n_evicted"] += 1
        else:
            self._n += 1
        self._t_last = t
        self._serial += 1

    # ------------------------------------------------------------------------------------------------
    @property
    def last_frame_time(self) -> float | None:
        """Timestamp of the newest buffered frame (None before the first)."""
        return self._t_last

    def _eps(self, t: float) -> float:
        return max(1e-9, 8.0 * float(np.spacing(abs(t))))

    def _fmt(self, t: float) -> str:
        return f"t={t:.3f} s ({t - self._t_last:+.3f} s from the newest frame)"

    def _build_window(self) -> _Window:
        if self._n == 0:
            raise NotReadyError("OnlinePredictor: no frame received yet")
        n, cap, J = self._n, self.capacity, self.n_joints
        order = (self._head - n + np.arange(n)) % cap
        times, poses, valid = self._t[order], self._x[order], self._valid[order]
        t_last = self._t_last
        eps = self._eps(t_last)
        grid = t_last - (self.t_in - 1 - np.arange(self.t_in)) / self.fps
        grid[-1] = t_last
        need = (self.t_in - 1) / self.fps
        if times[0] > grid[0] + eps:
            have = t_last - times[0]
            if self._counts["n_evicted"]:
                raise NotReadyError(
                    f"OnlinePredictor: the ring buffer ({cap} frames) covers only {have:.3f} s but the model's "
                    f"input needs {need:.3f} s ({self.t_in} frames at {self.fps:g} FPS): frames arrive faster "
                    f"than max_rate_hz={self.max_rate_hz:g}; raise max_rate_hz"
                )
            raise NotReadyError(
                f"OnlinePredictor: not ready: the buffered history covers {have:.3f} s, the model's input needs "
                f"{need:.3f} s ({self.t_in} frames at {self.fps:g} FPS)"
            )
        # frame bracket of each grid time: i0 = last frame <= g, i1 = first frame >= g (equal when exact)
        i0 = np.searchsorted(times, grid + eps, side="right") - 1
        exact = times[i0] >= grid - eps
        i1 = np.where(exact, i0, np.minimum(i0 + 1, n - 1))
        gaps = times[i1] - times[i0]
        worst = int(np.argmax(gaps))
        if gaps[worst] > self.max_gap_s + eps:
            raise GapError(
                f"OnlinePredictor: a gap of {gaps[worst]:.3f} s without frames, from {self._fmt(times[i0[worst]])} "
                f"to {self._fmt(times[i1[worst]])}, lies inside the model's input window; the limit is "
                f"max_gap_s={self.max_gap_s:g} s"
            )
        # per joint: p = last valid sample <= i0, q = first valid sample >= i1 (-1 / n when none)
        idx = np.arange(n)[:, None]
        last_valid = np.maximum.accumulate(np.where(valid, idx, -1), axis=0)
        next_valid = np.minimum.accumulate(np.where(valid, idx, n)[::-1], axis=0)[::-1]
        p = last_valid[i0]  # (t_in, J)
        q = next_valid[i1]
        g = grid[:, None]
        edge = np.zeros_like(p, dtype=bool)  # linear_hold: no later valid sample, held instead
        if self.fill in ("linear", "linear_hold"):
            filled = (p != i0[:, None]) | (q != i1[:, None])
            has = (p >= 0) & (q < n)
            span = np.where(has, times[np.clip(q, 0, n - 1)] - times[np.clip(p, 0, n - 1)], np.inf)
            ok = has & (span <= self.max_missing_joint_s + eps)
            if self.fill == "linear_hold":
                edge = (p >= 0) & (q >= n)
                age = np.where(edge, g - times[np.clip(p, 0, n - 1)], np.inf)
                ok |= edge & (age <= self.max_missing_joint_s + eps)
            bad = filled & ~ok
        else:
            filled = p != i0[:, None]
            has = p >= 0
            age = np.where(has, g - times[np.clip(p, 0, n - 1)], np.inf)
            bad = filled & ~(has & (age <= self.max_missing_joint_s + eps))
        if bad.any():
            k, j = (int(v) for v in np.argwhere(bad)[0])
            name = self.layout.joints[j]
            where = f"grid time {self._fmt(grid[k])}"
            if p[k, j] < 0:
                why = "it has no valid sample at or before that time in the buffer"
            elif self.fill == "linear_hold" and q[k, j] >= n:
                why = f"its last valid sample, at {self._fmt(times[p[k, j]])}, is {age[k, j]:.3f} s older"
            elif self.fill == "linear" and q[k, j] >= n:
                why = (f"it was last seen at {self._fmt(times[p[k, j]])} and is missing since (linear fill needs a "
                       "later valid sample; it is missing in the newest frame)")
            elif self.fill in ("linear", "linear_hold"):
                why = (f"its valid samples around it, at {self._fmt(times[p[k, j]])} and {self._fmt(times[q[k, j]])}, "
                       f"are {span[k, j]:.3f} s apart")
            else:
                why = f"its last valid sample, at {self._fmt(times[p[k, j]])}, is {age[k, j]:.3f} s older"
            raise GapError(
                f"OnlinePredictor: joint {name!r} (index {j}) of layout {self.layout.name} is missing at {where}: "
                f"{why}; the limit is max_missing_joint_s={self.max_missing_joint_s:g} s"
            )
        pc, qc = np.clip(p, 0, n - 1), np.clip(q, 0, n - 1)
        xp = poses[pc, np.arange(J)[None, :]]  # (t_in, J, 3)
        if self.fill in ("linear", "linear_hold"):
            tp, tq = times[pc], times[qc]
            dt = tq - tp
            w = np.clip(np.divide(g - tp, dt, out=np.zeros_like(dt), where=dt > 0), 0.0, 1.0)
            xq = poses[qc, np.arange(J)[None, :]]
            out = xp + w[..., None] * (xq - xp)
            if edge.any():
                out = np.where(edge[..., None], xp, out)  # held at the newest edge (xq is NaN there)
        else:
            out = xp
        n_filled_frames = int((gaps > _FILLED_GAP_FRAMES / self.fps + eps).sum())
        return _Window(grid, out.astype(np.float32), n_filled_frames, int(filled.sum()), float(gaps.max()))

    def _window(self) -> _Window:
        if self._cache_serial != self._serial:
            self._cache_serial, self._cache_window, self._cache_error = self._serial, None, None
            self._cache_future = None
            try:
                self._cache_window = self._build_window()
            except StreamError as e:
                self._cache_error = e
        if self._cache_error is not None:
            raise type(self._cache_error)(str(self._cache_error))  # a fresh exception: no traceback pile-up
        return self._cache_window

    def grid_window(self) -> tuple[np.ndarray, np.ndarray]:
        """The model input of the newest frame: grid times ``(t_in,)`` (float64 s) and poses ``(t_in, J, 3)``.

        Raises :class:`NotReadyError` or :class:`GapError` as ``predict_at`` would (staleness aside).
        """
        w = self._window()
        return w.times.copy(), w.poses.copy()

    # ------------------------------------------------------------------------------------------------
    def _now(self, now) -> float:
        if now is None:
            now = self.clock() if self.clock is not None else self._t_last
        try:
            now = float(now)
        except (TypeError, ValueError):
            raise ValueError(f"OnlinePredictor: now must be a time in seconds, got {now!r}") from None
        if not math.isfinite(now):
            raise ValueError(f"OnlinePredictor: now must be finite, got {now!r}")
        if now < self._t_last - self._eps(self._t_last):
            raise ValueError(
                f"OnlinePredictor: now={now:.6f} s is earlier than the newest frame at t={self._t_last:.6f} s; "
                "timestamps and now/clock must be on one clock (capture times, e.g. time.monotonic)"
            )
        return now

    def _check_fresh(self, now) -> float:
        """Age ``now - t_last`` of the newest frame, or StaleDataError / NotReadyError."""
        if self._t_last is None:
            raise NotReadyError("OnlinePredictor: no frame received yet")
        now = self._now(now)
        age = max(now - self._t_last, 0.0)
        if age > self.max_age_s + self._eps(now):
            raise StaleDataError(
                f"OnlinePredictor: the newest frame (t={self._t_last:.3f} s) is {age:.3f} s old at now={now:.3f} s; "
                f"the limit is max_age_s={self.max_age_s:g} s"
            )
        return age

    def ready(self, now: float | None = None) -> bool:
        """Whether ``predict_at`` at ``now`` would get fresh data and a complete window (never raises for data)."""
        try:
            self._check_fresh(now)
            self._window()
        except StreamError:
            return False
        return True

    def _future(self, window: _Window) -> np.ndarray:
        if self._cache_future is None:
            y = np.asarray(self.predictor.predict(window.poses))
            name = getattr(self.predictor, "name", type(self.predictor).__name__)
            shape = (self.t_out, self.n_joints, 3)
            if y.shape != shape:
                raise ValueError(
                    f"OnlinePredictor: predictor {name!r} returned shape {y.shape} for a ({self.t_in}, "
                    f"{self.n_joints}, 3) input; the protocol expects {shape}"
                )
            check_finite_output(y, f"OnlinePredictor: predictor {name!r}")
            # trajectory at horizons k / fps, k = 0 (the newest input frame) .. t_out
            self._cache_future = np.concatenate([window.poses[-1:].astype(np.float64), y.astype(np.float64)], 0)
        return self._cache_future

    def predict_at(self, lead_times_s, now: float | None = None) -> np.ndarray:
        """Poses ``(len(lead_times_s), J, 3)`` (float32) predicted ``lead_times_s`` seconds after ``now``.

        ``now`` defaults to ``clock()`` (or the newest frame's time without a clock). Lead 0 is the present
        estimate. Raises :class:`NotReadyError`, :class:`GapError` or :class:`StaleDataError` when the data
        do not meet the stated limits, and ``ValueError`` for a lead beyond the model's horizon
        (``(now - t_last) + lead > t_out / fps``), a negative or non-finite lead.
        """
        leads = np.asarray(lead_times_s, dtype=np.float64)
        if leads.ndim > 1 or leads.size == 0:
            raise ValueError(
                f"OnlinePredictor: lead_times_s must be a number or a non-empty 1-D sequence, got shape {leads.shape}"
            )
        leads = leads.reshape(-1)
        if not np.isfinite(leads).all() or (leads < 0).any():
            raise ValueError(f"OnlinePredictor: lead times must be finite and >= 0 seconds, got {leads.tolist()}")
        try:
            age = self._check_fresh(now)
            horizons = age + leads
            limit = self.horizon_s
            over = horizons > limit + 1e-9
            if over.any():
                i = int(np.argmax(over))
                raise ValueError(
                    f"OnlinePredictor: lead {leads[i]:g} s after now is {horizons[i]:.3f} s after the newest frame "
                    f"(data {age:.3f} s old + lead), beyond the model's horizon of {limit:.3f} s "
                    f"({self.t_out} frames at {self.fps:g} FPS)"
                )
            window = self._window()
        except (StreamError, ValueError):
            self._counts["n_refused"] += 1
            raise
        traj = self._future(window)
        x = np.clip(horizons * self.fps, 0.0, float(self.t_out))
        k0 = np.minimum(np.floor(x).astype(int), self.t_out - 1)
        w = (x - k0)[:, None, None]
        self._counts["n_predictions"] += 1
        return ((1.0 - w) * traj[k0] + w * traj[k0 + 1]).astype(np.float32)

    # ------------------------------------------------------------------------------------------------
    @property
    def status(self) -> StreamStatus:
        """Counters and the newest window's fill diagnostics (builds the window if not yet built)."""
        win, err = None, None
        if self._n:
            try:
                win = self._window()
            except StreamError as e:
                err = str(e)
        return StreamStatus(
            last_frame_time=self._t_last,
            n_buffered=self._n,
            capacity=self.capacity,
            n_accepted=self._serial,
            window_ok=None if not self._n else win is not None,
            window_error=err,
            grid_fill_ratio=None if win is None else win.n_filled_frames / self.t_in,
            n_filled_frames=None if win is None else win.n_filled_frames,
            n_filled_joints=None if win is None else win.n_filled_joints,
            max_gap_s=None if win is None else win.max_gap_s,
            **self._counts,
        )

    def __repr__(self) -> str:
        name = getattr(self.predictor, "name", type(self.predictor).__name__)
        return (f"OnlinePredictor({name!r}, layout={self.layout.name}, fps={self.fps:g}, t_in={self.t_in}, "
                f"t_out={self.t_out}, fill={self.fill!r}, max_gap_s={self.max_gap_s:g}, max_age_s={self.max_age_s:g}, "
                f"max_missing_joint_s={self.max_missing_joint_s:g}, capacity={self.capacity})")
