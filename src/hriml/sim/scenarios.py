"""The seed's robot tests as simulated closed loops (``../shared/seeds/000_2725329fa82151fe.txt`` §IV-V).

:class:`HandFollowing` (Table 2, Fig. 5)
    A UR5 moves the user's hand along one repeatable 3D loop at 30 % ("medium") and 60 % ("fast") of its
    maximum tool speed; the thermal + depth rig observes the person; the robot's end effector, a point with
    velocity and acceleration limits, follows either the current wrist estimate (the zero-velocity
    baseline) or a forecaster's prediction ``lead_s`` = 0.3 s ahead. Per run: RMSE per axis and overall,
    Eq. 12, over the moving part; 10 repetitions.
:class:`DangerZone` (Tables 3 and 4)
    The UR5 moves the hand in a straight line toward (``part="enter"``) or away from (``part="exit"``) the
    robot's end effector in the XY, XZ, YZ planes and in 3D at constant speed; the robot reacts when the
    (current or predicted) hand enters the zone and resumes when it leaves. The zone rule is a fixed radius
    (the seed's 30 cm) or ISO/TS 15066 speed and separation monitoring. Per run: the reaction time from the
    start of the hand's motion (the tables' column), the time the true hand crossed the same rule, and
    their difference (the robot's delay; negative = before the true crossing); at least 6 repetitions.

Every repetition draws its own person sway and sensor noise from ``SeedSequence([seed, variant, rep])``,
and every predictor of a repetition sees the *same* sensor frames, so the comparison is paired.

Hand-written: the scenarios are the seed's test protocols; the parts (rig, predictor, controllers) are
:mod:`hriml.sensing`, :mod:`hriml.runtime` and :mod:`hriml.sim`'s own modules.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from hriml.data.guided import guided_poses
from hriml.data.worker import person_in_front
from hriml.sensing import DepthNoise, DetectorModel, ThermalDepthRig
from hriml.sim.follower import PointFollower
from hriml.sim.loop import StageTimes, reference_stream, tick_times
from hriml.sim.paths import PLANE_DIRECTIONS, approach_path, hand_following_path
from hriml.sim.zones import RadiusZone, SpeedSeparationZone, ZoneMonitor
from hriml.skeleton import get_layout

__all__ = ["Scenario", "HandFollowing", "DangerZone", "RunRecord", "Truth", "TRUTH_HZ", "make_zone", "check_predictor"]

TRUTH_HZ = 120.0  # rate of the simulated true motion (the UR5 path and the body), as INHARD's capture


@dataclass
class RunRecord:
    """One (variant, predictor, repetition) run: its metrics, stage times and (optionally) its traces."""

    scenario: str
    variant: str
    predictor: str
    rep: int
    metrics: dict
    times: StageTimes
    trace: dict | None = None

    def row(self) -> dict:
        return {"scenario": self.scenario, "variant": self.variant, "predictor": self.predictor, "rep": self.rep,
                **self.metrics, **self.times.as_dict()}


@dataclass(frozen=True)
class Truth:
    """One repetition's true motion: ``t (T,)`` s and ``poses (T, J, 3)`` world at :data:`TRUTH_HZ`, what the
    controller is told (``info``: ``t_move``, ...), and the seconds it took to make it and to sense it."""

    variant: str
    rep: int
    t: np.ndarray
    poses: np.ndarray
    info: dict
    truth_s: float = 0.0
    sensing_s: float = 0.0


def check_predictor(name: str, p, layout: str, fps: float, lead_s: float, max_age_s: float) -> None:
    """Refuse a predictor whose joint layout, rate or horizon does not fit the scenario (one ValueError)."""
    lay = get_layout(layout).name
    if get_layout(p.layout).name != lay:
        raise ValueError(
            f"predictor {name!r}: joint layout {p.layout} does not match the scenario's {lay} (the rig delivers "
            f"{lay} joints); train with data.layout={lay} or run the scenario with scenario.layout={p.layout}"
        )
    if not math.isclose(float(p.fps), float(fps), rel_tol=1e-3):
        raise ValueError(
            f"predictor {name!r}: runs at {float(p.fps):g} FPS but the scenario streams at {float(fps):g} FPS "
            f"(the seed's sensing rate); train or export at {float(fps):g} FPS, or set scenario.fps"
        )
    need = lead_s + max_age_s
    have = p.t_out / float(p.fps)
    if have + 1e-9 < need:
        raise ValueError(
            f"predictor {name!r}: forecasts {have:.3f} s ahead but the scenario needs {need:.3f} s (lead "
            f"{lead_s:g} s + data up to {max_age_s:g} s old)"
        )


ZONE_RULES = {"radius": RadiusZone, "iso15066": SpeedSeparationZone}


def make_zone(cfg: dict):
    """A zone rule from its config: ``{rule: radius | iso15066, radius: {...}, iso15066: {...}}``.

    ``rule`` picks the rule; the block named after it holds that rule's parameters (the other block may stay,
    so a preset can switch rules with one override, ``scenario.zone.rule=iso15066``). A flat
    ``{rule: radius, radius: 0.3}`` is accepted too.
    """
    cfg = dict(cfg)
    rule = cfg.pop("rule", "radius")
    if rule not in ZONE_RULES:
        raise ValueError(f"zone rule {rule!r}: expected 'radius' (a fixed distance) or 'iso15066' (ISO/TS 15066 "
                         "speed and separation monitoring)")
    params = cfg.pop(rule, None)
    if not isinstance(params, dict):  # the flat form: the value of key `rule` is not a block
        params = {} if params is None else {rule: params}
        params.update({k: cfg.pop(k) for k in list(cfg) if k not in ZONE_RULES})
    unknown = [k for k in cfg if k not in ZONE_RULES]
    if unknown:
        raise ValueError(f"zone: unknown keys {unknown}; expected rule and the blocks {list(ZONE_RULES)}")
    return _kwargs(ZONE_RULES[rule], params, f"zone.{rule}")


def _kwargs(cls, cfg: dict | None, what: str):
    try:
        return cls(**dict(cfg or {}))
    except TypeError as e:
        raise ValueError(f"{what}: {e}") from None


class Scenario:
    """What the scenarios share: the rig, the predictor checks, the tick grid, repetitions and timing."""

    name = "scenario"
    metric_keys: tuple[str, ...] = ()

    def __init__(self, layout: str = "UPPER8", fps: float = 15.0, joint: str = "r_wrist", lead_s: float = 0.3,
                 control_hz: float = 50.0, preroll_s: float = 3.0, repetitions: int = 10, seed: int = 0,
                 rig: dict | None = None, online: dict | None = None, velocity_frames: int = 5):
        self.layout = get_layout(layout).name
        self.fps = float(fps)
        self.joint_name = joint
        self.joint = get_layout(layout).index(joint)
        if not (math.isfinite(lead_s) and lead_s >= 0):
            raise ValueError(f"lead_s must be a finite number >= 0 seconds, got {lead_s!r}")
        self.lead_s = float(lead_s)
        self.control_hz = float(control_hz)
        self.preroll_s = float(preroll_s)
        if int(repetitions) != repetitions or repetitions < 1:
            raise ValueError(f"repetitions must be an integer >= 1, got {repetitions!r}")
        self.repetitions = int(repetitions)
        self.seed = int(seed)
        if int(velocity_frames) != velocity_frames or velocity_frames < 2:
            raise ValueError(f"velocity_frames must be an integer >= 2, got {velocity_frames!r}")
        self.velocity_frames = int(velocity_frames)  # the hand's measured speed: LS slope over this many frames
        self.online = {"max_age_s": 0.35, "fill": "linear_hold", **dict(online or {})}
        rig = dict(rig or {})
        det = _kwargs(DetectorModel, rig.pop("detector", None), "scenario.rig.detector")
        noise = _kwargs(DepthNoise, rig.pop("depth_noise", None), "scenario.rig.depth_noise")
        try:
            self.rig = ThermalDepthRig(layout=self.layout, detector=det, depth_noise=noise, seed=self.seed,
                                       calibration_motion=person_in_front, **rig)
        except TypeError as e:
            raise ValueError(f"scenario.rig: {e}") from None
        t0 = time.perf_counter()
        self.calibration = self.rig.calibrate(seed=self.seed)
        self.calibration_s = time.perf_counter() - t0

    # -- to be provided by a scenario -------------------------------------------------------------------
    @property
    def variants(self) -> list[str]:
        raise NotImplementedError

    def _truth(self, variant: str, rng_seed: int) -> tuple[np.ndarray, np.ndarray, dict]:
        """True motion ``(t (T,), poses (T, J, 3) world)`` and what the controller needs to know."""
        raise NotImplementedError

    def _control(self, variant: str, ref, t_hi: np.ndarray, poses_hi: np.ndarray, info: dict,
                 keep_trace: bool) -> tuple[dict, dict | None]:
        raise NotImplementedError

    # -- shared -----------------------------------------------------------------------------------------
    def check(self, predictors: dict) -> None:
        for name, p in predictors.items():
            check_predictor(name, p, self.layout, self.fps, self.lead_s, float(self.online["max_age_s"]))

    def _seed(self, vi: int, rep: int) -> tuple[int, int]:
        ss = np.random.SeedSequence([self.seed, vi, rep])
        a, b = ss.generate_state(2)
        return int(a), int(b)

    def run(self, predictors: dict, variants: list[str] | None = None, repetitions: int | None = None,
            trace_reps: int = 1, progress: Callable[[str], None] | None = None) -> list[RunRecord]:
        """Every variant x repetition x predictor; the first ``trace_reps`` repetitions keep their traces."""
        self.check(predictors)
        variants = list(self.variants if variants is None else variants)
        unknown = [v for v in variants if v not in self.variants]
        if unknown:
            raise ValueError(f"{self.name}: unknown variants {unknown}; expected some of {self.variants}")
        reps = self.repetitions if repetitions is None else int(repetitions)
        records: list[RunRecord] = []
        for variant in variants:
            vi_all = self.variants.index(variant)
            for rep in range(reps):
                body_seed, sensor_seed = self._seed(vi_all, rep)
                t0 = time.perf_counter()
                t_hi, poses_hi, info = self._truth(variant, body_seed)
                t1 = time.perf_counter()
                obs = self.rig.observe(t_hi, poses_hi, seed=sensor_seed)
                truth = Truth(variant, rep, t_hi, poses_hi, info, t1 - t0, time.perf_counter() - t1)
                records += self._loop(predictors, truth, obs, keep_trace=rep < trace_reps)
                if progress:
                    progress(f"{self.name} {variant}: repetition {rep + 1}/{reps} done")
        return records

    def run_recorded(self, predictors: dict, truth: Truth, obs) -> list[RunRecord]:
        """The loop of every predictor over a recorded repetition (:func:`hriml.sim.recorded.read_recording`):
        its sensed frames ``obs`` in place of the rig's, scored against its ``truth``."""
        self.check(predictors)
        if truth.variant not in self.variants:
            raise ValueError(f"{self.name}: the recording's variant {truth.variant!r} is not one of this scenario's "
                             f"{self.variants}")
        if obs.layout != self.layout:
            raise ValueError(f"{self.name}: the recording's joints are in layout {obs.layout}, the scenario's in "
                             f"{self.layout}")
        return self._loop(predictors, truth, obs, keep_trace=True)

    def _loop(self, predictors: dict, truth: Truth, obs, keep_trace: bool) -> list[RunRecord]:
        """Each predictor online over the frames ``obs``, then the scenario's controller and metrics."""
        ticks = tick_times(float(truth.t[0]), float(truth.t[-1]), self.control_hz)
        out = []
        for name, p in predictors.items():
            ref = reference_stream(obs, p, ticks, self.joint, self.lead_s, self.online, self.velocity_frames)
            t3 = time.perf_counter()
            metrics, trace = self._control(truth.variant, ref, truth.t, truth.poses, truth.info, keep_trace)
            t4 = time.perf_counter()
            if trace is not None:  # the loop's input and per-tick output, for hriml.sim.record
                trace.update(sensed=obs, prediction=ref.position, prediction_ok=ref.ok, truth=truth)
            metrics.update(n_fallback_ticks=ref.n_fallback, n_held_ticks=ref.n_held, ok_share=float(ref.ok.mean()),
                           first_refusal=ref.first_error or "")
            times = StageTimes(sim_s=float(truth.t[-1] - truth.t[0]), truth_s=truth.truth_s,
                               sensing_s=truth.sensing_s, prediction_s=ref.seconds, control_s=t4 - t3,
                               n_frames=len(obs.capture_t), n_ticks=len(ticks))
            out.append(RunRecord(self.name, truth.variant, name, truth.rep, metrics, times, trace))
        return out


def _interp(t_hi: np.ndarray, x: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Linear interpolation of ``x`` (T, 3) at times ``t``."""
    return np.stack([np.interp(t, t_hi, x[:, c]) for c in range(3)], axis=-1)


class HandFollowing(Scenario):
    """Table 2 / Fig. 5: the end effector follows the (current or predicted) wrist."""

    name = "hand_following"

    def __init__(self, speeds: dict | None = None, duration_s: float = 30.0, follower: dict | None = None,
                 **kw):
        kw.setdefault("repetitions", 10)
        super().__init__(**kw)
        self.speeds = dict(speeds or {"medium": 0.3, "fast": 0.6})
        for k, v in self.speeds.items():
            if not (isinstance(v, (int, float)) and 0 < v <= 1):
                raise ValueError(f"hand_following.speeds.{k}: expected a fraction of the UR5's maximum speed in "
                                 f"(0, 1], got {v!r}")
        self.duration_s = float(duration_s)
        self.follower = dict(follower or {})
        _kwargs(PointFollower, {**self.follower, "dt": 1.0 / self.control_hz}, "hand_following.follower")

    @property
    def variants(self) -> list[str]:
        return list(self.speeds)

    def _truth(self, variant, rng_seed):
        path = hand_following_path(self.speeds[variant], t_start=self.preroll_s, duration_s=self.duration_s)
        t_end = self.preroll_s + self.duration_s
        t_hi = np.arange(int(round(t_end * TRUTH_HZ)) + 1) / TRUTH_HZ
        hand = path.position(t_hi)
        poses = guided_poses(hand, t_hi, layout=self.layout, seed=rng_seed)
        return t_hi, poses, {"t_move": self.preroll_s}

    def _control(self, variant, ref, t_hi, poses_hi, info, keep_trace):
        t = ref.t
        hand = _interp(t_hi, poses_hi[:, self.joint].astype(np.float64), t)
        fol = PointFollower(**self.follower, dt=1.0 / self.control_hz, x0=hand[0])
        ee = np.empty_like(hand)
        pos = ref.position
        for i in range(len(t)):
            r = pos[i]
            ee[i] = fol.step(fol.x if r[0] != r[0] else r)  # NaN (no reference yet): hold
        moving = t >= info["t_move"]
        err = ee[moving] - hand[moving]
        sq = err * err
        m = {
            "rmse_x": float(np.sqrt(sq[:, 0].mean())), "rmse_y": float(np.sqrt(sq[:, 1].mean())),
            "rmse_z": float(np.sqrt(sq[:, 2].mean())),
            "rmse": float(np.sqrt(sq.sum(1).mean())),  # Eq. 12
            "error_p95": float(np.percentile(np.linalg.norm(err, axis=1), 95)),
        }  # fmt: skip
        trace = None
        if keep_trace:
            trace = {"t": t, "hand": hand, "ee": ee, "reference": pos.copy(), "t_move": info["t_move"]}
        return m, trace


class DangerZone(Scenario):
    """Tables 3 and 4: reaction to the hand entering (``part="enter"``) or leaving (``"exit"``) the zone."""

    name = "danger_zone"

    def __init__(self, part: str = "enter", planes: list[str] | None = None, speed: float = 0.15,
                 accel: float = 1.2, d_far: float = 0.55, d_near: float = 0.1, end_effector=(0.0, 0.95, 1.1),
                 post_s: float = 1.5, zone: dict | None = None, hysteresis: float = 0.0, **kw):
        kw.setdefault("repetitions", 6)
        super().__init__(**kw)
        if part not in ("enter", "exit"):
            raise ValueError(f"danger_zone.part: expected 'enter' (toward the robot) or 'exit' (away), got {part!r}")
        self.part = part
        self.name = f"danger_zone_{part}"
        self.planes = list(planes or ["XY", "XZ", "YZ", "XYZ"])
        bad = [p for p in self.planes if p not in PLANE_DIRECTIONS]
        if bad:
            raise ValueError(f"danger_zone.planes: unknown {bad}; expected some of {list(PLANE_DIRECTIONS)}")
        if not 0 < d_near < d_far:
            raise ValueError(f"danger_zone: expected 0 < d_near < d_far, got d_near={d_near}, d_far={d_far}")
        self.speed, self.accel = float(speed), float(accel)
        self.d_far, self.d_near = float(d_far), float(d_near)
        self.end_effector = np.asarray(end_effector, dtype=np.float64).reshape(3)
        self.post_s = float(post_s)
        self.zone_cfg = dict(zone or {"rule": "radius", "radius": 0.30})
        self.zone = make_zone(self.zone_cfg)
        self.hysteresis = float(hysteresis)

    @property
    def variants(self) -> list[str]:
        return list(self.planes)

    def _truth(self, variant, rng_seed):
        d0, d1 = (self.d_far, self.d_near) if self.part == "enter" else (self.d_near, self.d_far)
        path = approach_path(self.end_effector, PLANE_DIRECTIONS[variant], d0, d1, self.speed, self.accel,
                             t_start=self.preroll_s)
        t_end = path.t_end + self.post_s
        t_hi = np.arange(int(round(t_end * TRUTH_HZ)) + 1) / TRUTH_HZ
        hand = path.position(t_hi)
        poses = guided_poses(hand, t_hi, layout=self.layout, seed=rng_seed)
        return t_hi, poses, {"t_move": self.preroll_s, "t_stop": path.t_end}

    def _monitor(self, t, pos, vel, ok_mask) -> ZoneMonitor:
        mon = ZoneMonitor(self.zone, hysteresis=self.hysteresis, start_active=self.part == "exit")
        ee = self.end_effector
        for i in range(len(t)):
            if not ok_mask[i]:
                continue
            d_vec = pos[i] - ee
            d = math.sqrt(d_vec[0] ** 2 + d_vec[1] ** 2 + d_vec[2] ** 2)
            v_h = -float(vel[i] @ d_vec) / max(d, 1e-9)  # approach speed: the distance's rate of decrease
            mon.update(float(t[i]), d, v_h=max(v_h, 0.0), v_r=0.0)
        return mon

    def _event(self, mon: ZoneMonitor) -> float:
        e = mon.first_enter if self.part == "enter" else mon.first_exit
        return math.nan if e is None else float(e)

    def _control(self, variant, ref, t_hi, poses_hi, info, keep_trace):
        t = ref.t
        ok = ~np.isnan(ref.position[:, 0])
        mon = self._monitor(t, ref.position, ref.velocity, ok)
        true_pos = _interp(t_hi, poses_hi[:, self.joint].astype(np.float64), t)
        true_vel = np.gradient(true_pos, t, axis=0)
        true_mon = self._monitor(t, true_pos, true_vel, np.ones(len(t), dtype=bool))
        t_react, t_true = self._event(mon), self._event(true_mon)
        t0 = info["t_move"]
        m = {
            "reaction_time": t_react - t0,  # from the start of the hand's motion (the tables' column)
            "true_time": t_true - t0,  # when the true hand met the same rule
            "delay": t_react - t_true,  # the robot's lateness (negative: before the true crossing)
            "reacted": bool(math.isfinite(t_react)),
            "early_events": int(sum(1 for te, _ in mon.events if te < t0)),  # zone events before the hand moved
        }
        trace = None
        if keep_trace:
            ee = self.end_effector
            trace = {"t": t, "distance": np.linalg.norm(ref.position - ee, axis=1),
                     "true_distance": np.linalg.norm(true_pos - ee, axis=1), "t_move": t0,
                     "t_react": t_react, "t_true": t_true}
        return m, trace


SCENARIOS = {"hand_following": HandFollowing, "danger_zone": DangerZone}
