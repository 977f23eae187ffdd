"""The multi-human tasks of the context-aware MHRI seed (``../shared/seeds/002_4aff0bbf65384545.txt`` §2.1,
Fig. 1, §5.6, Table V), simulated with a UR5 under the seed's controller.

The robot (:class:`SimulatedUR5`), the whole pipeline of the seed's Fig. 7 at 50 Hz: each 20 ms control step
the task goal becomes a target through the potential field of Eqs. 10-13 (attraction to the goal, repulsion
from every joint of every obstacle closer than ``tau_d``) clamped to the workspace and above the table top
(``TABLE_CLEARANCE_M``, this package's addition), the target becomes joint references by the UR5's inverse
kinematics (the solution nearest the robot's joints on the arm's own IK branch; a target the branch cannot reach
is pulled back toward the tool, :meth:`SimulatedUR5.reference`), the first-order filter of Eq. 23 smooths the
joint reference (alpha = e^{-1/3} per step, the seed's T_s = 1 sample and tau = 3 samples of §5.5;
``filter_alpha=None`` takes it out), and the joint-space MPC of Eqs. 16-22 (PANOC + augmented Lagrangian;
the preset by name, ``mpc="seed"``) gives the joint accelerations, integrated exactly (the double integrator
of Eq. 17). A solver that does not converge never sends its command: the robot brakes (``safe_stop``) and the
step is counted.

The obstacles pass through an :class:`~hriml.robot.obstacles.ObstacleMemory` (``guard=True``): a missing
(NaN) joint or a dropped person stays an obstacle where it was last seen for ``hold_s``, and when the newest
frame is older than ``max_age_s`` the robot makes a protective stop (full deceleration, counted in
``stopped_steps``) until a fresh frame arrives.

The people: each person's right hand follows a script of minimum-jerk moves (rest, reach, hold, retreat)
that reacts to the robot's events (an operator comes to take a block once the robot has brought it); the
body follows the hand (:func:`hriml.data.guided.guided_poses`, a subject of the synthetic generator). The
robot perceives every joint at ``perception_hz`` with Gaussian noise ``perception_noise_m`` (a stand-in
for the seed's monocular 3D pose estimator, issue 6).

Perception hook (``run_task(perception=...)``): an object called at each perception tick as
``perception(t, truth)`` with the true poses ``(P, 17, 3)`` (``INHARD17``, ``robot_base``) that returns a
:class:`Percept`: the perceived joints ``(P', J, 3)`` (``robot_base``, any ``J``, NaN = missing), which of the
perceived people are operators, and the stage timings (ms). It replaces ``truth + noise`` (the noise is still
drawn and discarded, so the people's scripts draw the same random numbers as without the hook). In the
collaboration tasks only the perceived non-operators are obstacles, **by the perception's own operator
identification** (seed §3.4), not by the scripted roles; in the safety tasks every perceived person is one.
When the task has scripted operators, a registration phase of ``registration_s`` seconds runs before
``t = 0``: the operators hold a T-pose (both arms straight out sideways), everybody else rests, the robot
stands still; these ticks feed the perception only (no metric counts them). Each perception tick of the task
is recorded in ``TrialResult.ticks``: the perception's timings, ``control_ms`` (the robot's step on that
tick: potential field, IK and MPC) and the end-to-end latency from frame to robot command
``latency_ms = timings["total"] + control_ms``. A hook may have ``start(task=, roles=)``, called once before
the first tick (the scripted roles, for its own bookkeeping). With ``perception=None`` (the default) nothing
changes.

Tasks (Fig. 1):

``safety_static`` / ``safety_dynamic`` (Fig. 1a, §5.6.3)
    The robot moves back and forth between two points; a person's hand rests on the straight path
    (static) or sweeps across it (dynamic). A trajectory (one move) is *safe* when the end effector reaches
    its goal within ``timeout_s`` and never comes closer than ``contact_m`` to a joint. Safety rate = safe
    trajectories / trajectories (seed: 96 % static, 90 % dynamic; §5.6.2: "the percentage of trajectories that
    the robot can safely avoid human interference").
``safety_step_in`` (a stress test, not in the seed)
    The safety trial's robot; a person darts a hand (0.45 s minimum-jerk move, up to ~1.5 m/s) into the path
    0.15 m ahead of the moving tool, holds it there 1-2 s, withdraws and waits 2-5 s.
``safety_crossing`` (a stress test, not in the seed)
    The safety trial's robot; two people (the multi-operator cast's subjects) sweep their hands across the path
    at the same time in opposite directions, crossing above its middle, at random times.
``autonomous`` (Table V row 1)
    The robot carries ``n_blocks`` blocks from the pick point to the place point on its own; a non-operator
    reaches into the workspace now and then.
``operator_nonoperator`` (Fig. 1b, Table V row 2)
    The robot brings each block to a hand-over point and waits until the operator takes it; a non-operator
    reaches into the workspace now and then.
``multi_operator`` (Fig. 1c, Table V row 3)
    Two operators take turns holding up a marked object (publishing a task point, Eqs. 14-15: the object's
    pose through the tool camera); the robot takes it from the hand and puts it in the basket.

Team metrics (Table V, after the seed's §5.6.2 and its ref. [54]), each a share of the trial's duration:

- ``effectiveness``: share of the blocks delivered before ``max_time_s`` (1.0 = the task was completed).
- ``efficiency_s``: time to complete the task (the seed's "Effic. (s)").
- ``h_idle``: human idle time: the share of time a person is inactive (not moving the hand for a task and
  not inside the robot's safety threshold), averaged over the people.
- ``r_idle``: robot idle time: the share of time the robot waits (for an operator's task point or for the
  operator to take a block).
- ``c_act``: concurrent activity: the share of time the robot and at least one person are active at once.
- ``i_del``: interference delay: the share of time a non-operator is inside the robot's safety threshold
  ``tau_d`` while the robot works (included in ``c_act``; 0 when every person is an operator).

Safety measured on the true poses every control step (:class:`hriml.sim.separation.SafetyMonitor`, whose
docstring defines them): ``sep_min_m`` (closest body capsule to robot link capsule), ``contacts`` and
``contact_s``, ``psd_s`` / ``psd_measured_s`` (time inside the ISO/TS 15066 protective separation distance),
``near_s`` and ``v_near_max_mps`` (the robot's largest point speed while a person is within ``near_m``),
``v_max_mps``, over the *guarded* people: everyone in the safety trials; in a collaboration everyone but the
operator exchanging an object with the robot (hand-over, taking the held object) and for 2 s after it. The
seed's own criterion is kept beside them: ``contacts_5cm`` and ``closest_m`` (the tool within ``contact_m``
of a joint) and ``safety_rate``. Smoothness: ``jerk_rms`` (tool) and ``ref_gap_rms_m`` (the tool's distance
from the IK's unfiltered reference), defined in ``_smoothness``. ``dropout_s`` > 0 makes perception drop a
person for that long whenever the person comes within ``dropout_near_m`` of the tool.

Table V and the safety rates over seeds: ``hriml-bench multihuman`` (:mod:`hriml.bench.multihuman`).

Hand-written: the task scripts and metric bookkeeping are the seed's protocol; the parts are
:mod:`hriml.robot` (kinematics, targets, MPC) and :mod:`hriml.data.guided` (the people).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from hriml.data.gestures import t_pose
from hriml.data.guided import guided_poses, place_for
from hriml.data.synthetic import make_subjects, minimum_jerk
from hriml.robot.filters import FirstOrderFilter
from hriml.robot.mpc import JointMPC, MPCConfig, SolverNotConverged, safe_stop
from hriml.robot.obstacles import ObstacleMemory
from hriml.robot.targets import TargetGenerator
from hriml.robot.ur5 import MAX_REACH, R_DOWN, fk, ik, ik_branch, jacobian
from hriml.sim.separation import SafetyMonitor

__all__ = ["SimulatedUR5", "HandScript", "TASKS", "SAFETY_TASKS", "MPC_PRESETS", "FILTER_ALPHA", "run_task",
           "TrialResult", "Percept", "t_pose"]

SAFETY_TASKS = ("safety_static", "safety_dynamic", "safety_step_in", "safety_crossing")
TASKS = ("safety_static", "safety_dynamic", "autonomous", "operator_nonoperator", "multi_operator", "safety_step_in",
         "safety_crossing")  # appended, not sorted: a task's index seeds its random numbers
#: Eq. 23's alpha per 20 ms control step: the seed's T_s = 1 (one sample), tau = 3 (samples), alpha = e^{-1/3}
FILTER_ALPHA = math.exp(-1.0 / 3.0)
#: the joint MPC's presets by name (the seed's §5.5 values: :class:`MPCConfig`'s defaults)
MPC_PRESETS = {"seed": MPCConfig()}

# scene (the robot_base frame, z up, metres): the UR5 stands on a table 0.8 m high, the people on the floor
# facing it across the table (along -x); pick, place and hand-over points above the table top
PICK = np.array([0.40, -0.40, 0.20])
PLACE = np.array([0.40, 0.40, 0.20])
HANDOVER = np.array([0.45, 0.20, 0.30])
BASKET = np.array([0.30, -0.40, 0.25])
# tool down 0.35 m above the table in front of the robot, elbow up (IK branch of q2 < 0, q3 < 0); the old home
# (0, -1.9, 1.9, -1.571, -1.571, 0) held the tool behind the base, and the way forward over the shoulder singularity
# left the arm elbow-down, its forearm sweeping at table height through the people's arms
HOME_Q = np.array([0.27638, -1.79326, -1.53134, 1.75381, -1.57080, 1.84718])
BASE_HEIGHT = 0.8  # the robot base above the people's floor
#: the lowest tool-flange target above the table top the robot stands on (z = 0 of robot_base): the tool capsule's
#: radius (0.04 m, :data:`hriml.robot.collision.LINK_RADII`) and 1 cm. The seed's clamp is a spherical shell only;
#: without this floor the potential field pushed the tool up to 0.15 m into the table (this package's addition)
TABLE_CLEARANCE_M = 0.05
#: bisection steps when a target is out of the arm's IK branch: the target is pulled back toward the tool to the
#: farthest point the branch reaches, to 1/64 of the step
_BRANCH_BISECTIONS = 6


# ------------------------------------------------------------------------------------------ the robot

class SimulatedUR5:
    """A UR5 whose end effector is driven toward a goal by the seed's controller, Fig. 7 (module docstring).

    ``step(goal, people, stop=False)`` advances one control period ``dt`` and returns the end-effector position
    (``robot_base`` frame = world): potential field + workspace clamp (Eqs. 10-13) -> IK -> the first-order filter
    (Eq. 23) on the joint reference when ``filter`` is given -> joint MPC -> the double integrator (Eq. 18).
    ``people``: the obstacles' joints ``(P, J, 3)`` (NaN = missing). ``stop=True`` is a protective stop: the
    robot brakes at full deceleration (``safe_stop``) whatever the goal, and the filter restarts from the
    robot's joints afterwards. ``q_ref_raw`` is the IK's reference, ``q_ref`` what the MPC was given.
    """

    def __init__(self, q0=HOME_Q, dt: float = 0.02, tau_d: float = 0.30, delta: float = 0.6, mpc=None,
                 targets=None, filter: FirstOrderFilter | None = None):
        self._fk = fk
        self.dt = float(dt)
        self.q = np.array(q0, dtype=np.float64)
        self.qdot = np.zeros(6)
        self.u = np.zeros(6)
        self.q_ref_raw = self.q.copy()
        self.q_ref = self.q.copy()
        self.mpc = mpc or JointMPC(MPCConfig())
        self.targets = targets or TargetGenerator(tau_d=tau_d, delta=delta, R=MAX_REACH)
        self.filter = filter.reset(self.q) if filter is not None else None
        self.branch = ik_branch(self.q)  # the arm's IK branch, kept for the whole task (:meth:`reference`)
        self.tau_d = float(tau_d)
        self.n_unreachable = 0
        self.n_not_converged = 0
        self.n_stopped = 0
        self.solve_s = 0.0
        self.n_steps = 0

    @property
    def ee(self) -> np.ndarray:
        return self._fk(self.q)[:3, 3].copy()

    def step(self, goal: np.ndarray, people: np.ndarray | None, stop: bool = False) -> np.ndarray:
        if stop:
            self.n_stopped += 1
            u = safe_stop(self.qdot, self.mpc.config.qddot_max, self.dt)
            if self.filter is not None:
                self.filter.reset(self.q)
            self.q_ref_raw = self.q_ref = self.q.copy()
        else:
            u = self._control(goal, people)
        self.n_steps += 1
        dt = self.dt
        self.q = self.q + self.qdot * dt + 0.5 * u * dt * dt  # Eq. 18, exact for constant u
        self.qdot = self.qdot + u * dt
        self.u = u
        return self.ee

    def _control(self, goal: np.ndarray, people: np.ndarray | None) -> np.ndarray:
        """Fig. 7 from the goal to the joint accelerations of this step."""
        ee = self.ee
        target = np.array(self.targets.step(ee, goal, people), dtype=np.float64)  # Eqs. 10-13 + the workspace clamp
        target[2] = max(target[2], TABLE_CLEARANCE_M)  # the table top
        q_ref = self.reference(ee, target)
        if q_ref is not None:
            self.q_ref_raw = q_ref  # else keep the previous joint reference: never command a wrong pose
        self.q_ref = self.filter.step(self.q_ref_raw) if self.filter is not None else self.q_ref_raw  # Eq. 23
        t0 = time.perf_counter()
        try:
            u = self.mpc.step(self.q, self.qdot, self.q_ref)
        except SolverNotConverged:
            self.n_not_converged += 1
            u = safe_stop(self.qdot, self.mpc.config.qddot_max, self.dt)
        self.solve_s += time.perf_counter() - t0
        return u

    def reference(self, ee: np.ndarray, target: np.ndarray) -> np.ndarray | None:
        """The IK's joint reference for the tool (pointing down) at ``target``: the solution nearest the robot's
        joints **on the arm's own IK branch** ``branch`` (:func:`~hriml.robot.ur5.ik_branch`: shoulder, wrist, elbow;
        the start pose's, kept for the task, so an overshoot through a singularity does not change it). A target
        the branch cannot reach (counted in ``n_unreachable``) is pulled back along the segment from the tool ``ee``
        to the farthest point the branch reaches (bisection); None when not even the tool's neighbourhood is.

        The nearest solution of all 8 may lie on another branch, radians away (the shoulder turned over, the elbow
        down): the MPC would then drive the arm through a reconfiguration whose Cartesian path nobody planned,
        which is not the small step toward the target the potential field asked for (in the static safety trial
        14 % of the steps, and every capsule contact of the first runs)."""
        branch = self.branch

        def on_branch(p: np.ndarray) -> np.ndarray | None:
            T = np.eye(4)
            T[:3, :3], T[:3, 3] = R_DOWN, p
            for q in ik(T, q_ref=self.q):  # nearest first
                b = ik_branch(q)
                if all(c == 0 or c == d for c, d in zip(branch, b)):
                    return q
            return None

        q = on_branch(target)
        if q is not None:
            return q
        self.n_unreachable += 1
        lo, hi = 0.0, 1.0
        for _ in range(_BRANCH_BISECTIONS):
            mid = 0.5 * (lo + hi)
            q_mid = on_branch(ee + mid * (target - ee))
            if q_mid is not None:
                lo, q = mid, q_mid
            else:
                hi = mid
        return q

    def moving(self, eps: float = 0.02) -> bool:
        return float(np.abs(self.qdot).max()) > eps


# ------------------------------------------------------------------------------------------ the people

@dataclass
class HandScript:
    """A person's right hand as a queue of minimum-jerk moves; the body follows (``guided_poses``).

    ``busy(t)`` is True while an *active* move or hold runs (the person works on the task).
    """

    name: str
    role: str  # "operator" | "nonoperator"
    rest: np.ndarray
    reach_points: np.ndarray  # every point the script may send the hand to (fixes the stance)
    seed: int = 0
    subject_index: int = 0

    def __post_init__(self):
        self.rest = np.asarray(self.rest, dtype=np.float64)
        self.subject = make_subjects(self.subject_index + 1)[self.subject_index]
        pts = np.vstack([self.rest[None], np.asarray(self.reach_points, dtype=np.float64)])
        self._lift = np.array([0.0, 0.0, BASE_HEIGHT])  # robot_base -> the people's floor frame
        self.stance = place_for(pts + self._lift, self.subject, facing=(-1.0, 0.0, 0.0))
        self.moves: list = []  # (t0, t1, p0, p1, active)
        self.free_at = 0.0
        self.last = self.rest.copy()
        self.version = 0  # counts the changes of the queue (the truth's cache is recomputed on a change)

    def schedule(self, t0: float, p, duration: float, active: bool = True) -> float:
        """Append a move to ``p`` starting no earlier than ``t0`` (and the end of the queue); its end time."""
        start = max(float(t0), self.free_at)
        p = np.asarray(p, dtype=np.float64)
        self.moves.append((start, start + duration, self.last.copy(), p, active))
        self.free_at, self.last = start + duration, p
        self.version += 1
        return start + duration

    def hold(self, t0: float, duration: float, active: bool = True) -> float:
        return self.schedule(t0, self.last, duration, active)

    def interrupt(self, t: float) -> None:
        """Stop whatever the hand does at ``t`` (it stays where it is) and forget the rest of the queue."""
        here = self.hand(t)
        self.moves = [m for m in self.moves if m[1] <= t]
        self.moves.append((t, t, here, here, False))
        self.free_at, self.last = t, here
        self.version += 1

    def hand(self, t: float) -> np.ndarray:
        for t0, t1, p0, p1, _ in reversed(self.moves):
            if t0 <= t < t1:
                return p0 + (p1 - p0) * float(minimum_jerk((t - t0) / (t1 - t0)))
            if t1 <= t:
                return p1.copy()
        return self.rest.copy()

    def busy(self, t: float) -> bool:
        return any(t0 <= t < t1 and active for t0, t1, _, _, active in self.moves)

    def poses(self, t: float) -> np.ndarray:
        """The whole body ``(17, 3)`` (INHARD17, ``robot_base`` frame) with the hand where the script puts it."""
        return self.poses_at(np.array([t]))[0]

    def poses_at(self, ts) -> np.ndarray:
        """The body at the times ``ts`` ``(T,)`` at once: ``(T, 17, 3)`` (one call of ``guided_poses``)."""
        ts = np.asarray(ts, dtype=np.float64).reshape(-1)
        hands = np.stack([self.hand(float(t)) for t in ts]) + self._lift
        return guided_poses(hands, ts, subject=self.subject, stance=self.stance, layout="INHARD17", seed=self.seed,
                            look_at=(0.0, 0.0)) - self._lift


# ------------------------------------------------------------------------------------------ trials

@dataclass
class TrialResult:
    task: str
    seed: int
    metrics: dict
    seconds: float
    ticks: list | None = None  # with a perception hook: one dict per perception tick (see the module doc)
    ee_path: np.ndarray | None = None  # the tool's position after each control step (n, 3), robot_base


@dataclass
class Percept:
    """What a perception hook returns for one tick: ``joints (P', J, 3)`` (``robot_base``, NaN = missing),
    ``operators (P',)`` bool (identified operators), ``timings`` ms per stage (``"total"``: frame to people),
    ``ids (P',)`` the people's track ids (None: the row index), ``stamp`` the frame's capture time (s; None: now).
    A hook may return None: no new frame this tick."""

    joints: np.ndarray
    operators: np.ndarray
    timings: dict = field(default_factory=dict)
    ids: np.ndarray | None = None
    stamp: float | None = None


def _min_dist(ee: np.ndarray, joints: np.ndarray | None) -> float:
    if joints is None or not joints.size:
        return math.inf
    d = np.linalg.norm(joints.reshape(-1, 3) - ee, axis=1)
    d = d[np.isfinite(d)]
    return float(d.min()) if len(d) else math.inf


def _people(task: str, seed: int, rng, max_time_s: float) -> list[HandScript]:
    if task.startswith("safety"):
        return _safety_people(task, seed, rng, max_time_s)
    n_ops = {"autonomous": 0, "operator_nonoperator": 1, "multi_operator": 2}[task]
    people = [HandScript(f"operator{i + 1}", "operator", rest=np.array([0.80, 0.15 - 0.5 * i, 0.15]),
                         reach_points=np.array([HANDOVER + [0.05, -0.5 * i, 0.0], HANDOVER + [0.05, -0.5 * i, 0.1]]),
                         seed=seed + 10 + i, subject_index=1 + i) for i in range(n_ops)]
    if task != "multi_operator":
        people.append(HandScript("nonoperator", "nonoperator", rest=np.array([0.80, -0.05, 0.15]),
                                 reach_points=np.array([[0.45, -0.05, 0.30], [0.50, 0.0, 0.35]]),
                                 seed=seed + 20, subject_index=4))
    return people


def _safety_people(task: str, seed: int, rng, max_time_s: float) -> list[HandScript]:
    """The obstacles of the safety trials (module docstring); ``safety_step_in``'s darts are scheduled by the
    trial (they aim ahead of the tool)."""
    mid = 0.5 * (PICK + PLACE) - np.array([0.0, 0.0, 0.05])  # a hand on the path, just below the tool
    sweep = np.array([mid + [0.05, -0.2, 0.0], mid + [0.05, 0.2, 0.0]])
    if task == "safety_crossing":
        return _crossing_people(mid, seed, rng, max_time_s)
    pts = {"safety_static": np.array([mid]), "safety_dynamic": sweep,
           "safety_step_in": np.array([mid + [0.0, -0.25, 0.05], mid + [0.0, 0.25, 0.05]])}[task]
    h = HandScript("obstacle", "nonoperator", rest=mid + np.array([0.30, 0.0, 0.0]), reach_points=pts, seed=seed)
    if task == "safety_static":  # the hand rests in the middle of the robot's path (§5.6.3)
        h.hold(h.schedule(0.0, mid + rng.normal(0.0, 0.01, 3), 1.0), max_time_s)
    elif task == "safety_dynamic":  # the hand moves into the path at random places and times, pauses, moves on
        t = rng.uniform(0.0, 2.0)
        while t < max_time_s:
            on_path = sweep[0] + rng.uniform(0.0, 1.0) * (sweep[1] - sweep[0]) + rng.normal(0.0, 0.02, 3)
            t = h.hold(h.schedule(t, on_path, rng.uniform(0.6, 1.2)), rng.uniform(0.3, 1.5))
            if rng.random() < 0.5:
                t = h.hold(h.schedule(t, h.rest, rng.uniform(0.6, 1.2)), rng.uniform(0.5, 3.0))
    return [h]


def _crossing_people(mid: np.ndarray, seed: int, rng, max_time_s: float) -> list[HandScript]:
    """Two people (the multi-operator cast's subjects) whose hands sweep across the robot's path at the same time
    in opposite directions, crossing each other above its middle, at random times."""
    ends = [np.array([mid + [0.03, -0.15, 0.0], mid + [0.03, 0.15, 0.0]]),
            np.array([mid + [0.10, 0.15, 0.05], mid + [0.10, -0.15, 0.05]])]
    people = [HandScript(f"crosser{i + 1}", "nonoperator", rest=mid + np.array([0.30, (-0.2, 0.2)[i], 0.0]),
                         reach_points=ends[i], seed=seed + 10 + i, subject_index=1 + i) for i in range(2)]
    t = rng.uniform(0.5, 2.5)
    while t < max_time_s:
        sweep_s = rng.uniform(1.0, 1.6)
        for h, (a, b) in zip(people, ends):
            end = h.hold(h.schedule(h.hold(h.schedule(t, a, 0.8), 0.2), b, sweep_s), 0.3)
            h.schedule(end, h.rest, 1.0)
        t = max(h.free_at for h in people) + rng.uniform(1.0, 4.0)
    return people


def run_task(task: str, seed: int = 0, n_blocks: int = 6, n_trajectories: int = 10, dt: float = 0.02,
             perception_hz: float = 10.0, perception_noise_m: float = 0.02, tau_d: float = 0.30,
             contact_m: float = 0.05, timeout_s: float = 20.0, max_time_s: float = 600.0,
             reach_tol_m: float = 0.02, perception=None, registration_s: float = 2.0,
             filter_alpha: float | None = FILTER_ALPHA, mpc: str | MPCConfig = "seed", guard: bool = True,
             hold_s: float = 1.0, max_age_s: float = 0.3, dropout_s: float = 0.0, dropout_near_m: float = 0.35,
             near_m: float = 0.30) -> TrialResult:
    """One trial of ``task`` (see :data:`TASKS`); metrics as in the module docstring.

    ``perception``: ``None`` (truth + Gaussian noise) or a hook ``perception(t, truth) -> Percept``; with a hook,
    ``registration_s`` seconds of T-pose registration first when the task has operators (module docstring).
    ``filter_alpha``: Eq. 23's alpha per control step on the joint reference (None: no filter). ``mpc``: a name of
    :data:`MPC_PRESETS` or an :class:`MPCConfig`. ``guard``: the obstacles go through an
    :class:`~hriml.robot.obstacles.ObstacleMemory` (``hold_s``; a frame older than ``max_age_s`` stops the robot);
    False: the last frame as it is. ``dropout_s`` > 0: perception drops a person for that long each time the
    person comes within ``dropout_near_m`` of the tool. ``near_m``: the distance of ``v_near_max_mps``.
    """
    if task not in TASKS:
        raise ValueError(f"task {task!r}: expected one of {list(TASKS)}")
    wall0 = time.perf_counter()
    trial = _Trial(task, seed, n_blocks=n_blocks, n_trajectories=n_trajectories, dt=dt, perception_hz=perception_hz,
                   perception_noise_m=perception_noise_m, tau_d=tau_d, contact_m=contact_m, timeout_s=timeout_s,
                   max_time_s=max_time_s, reach_tol_m=reach_tol_m, perception=perception)
    trial.configure(filter_alpha=filter_alpha, mpc=mpc, guard=guard, hold_s=hold_s, max_age_s=max_age_s,
                    dropout_s=dropout_s, dropout_near_m=dropout_near_m, near_m=near_m)
    if perception is not None:
        trial.register(registration_s)
    n = trial.run()
    return TrialResult(task, seed, trial.metrics(n), time.perf_counter() - wall0, trial.ticks,
                       trial.ee_log[:trial.n_control].copy())


def mpc_config(mpc: str | MPCConfig) -> MPCConfig:
    """An :class:`MPCConfig` from a preset name of :data:`MPC_PRESETS` or the config itself."""
    if isinstance(mpc, MPCConfig):
        return mpc
    if mpc not in MPC_PRESETS:
        raise ValueError(f"mpc preset {mpc!r}: expected one of {sorted(MPC_PRESETS)} or an MPCConfig")
    return MPC_PRESETS[mpc]


class _Trial:
    """One trial of :func:`run_task` as named steps: the cast and the robot, the registration, and per control step
    the true poses, perception, the non-operators' intrusions, the task's progress, the robot's step and the
    activity and safety bookkeeping.
    """

    def __init__(self, task: str, seed: int, *, n_blocks: int, n_trajectories: int, dt: float, perception_hz: float,
                 perception_noise_m: float, tau_d: float, contact_m: float, timeout_s: float, max_time_s: float,
                 reach_tol_m: float, perception):
        self.task, self.safety = task, task.startswith("safety")
        self.n_blocks, self.n_trajectories, self.dt = n_blocks, n_trajectories, dt
        self.perception_hz, self.perception_noise_m, self.perception = perception_hz, perception_noise_m, perception
        self.tau_d, self.contact_m, self.timeout_s = tau_d, contact_m, timeout_s
        self.max_time_s, self.reach_tol_m = max_time_s, reach_tol_m
        self.rng = np.random.default_rng(np.random.SeedSequence([seed, TASKS.index(task)]))
        self.people = _people(task, seed, self.rng, max_time_s)
        self.nonops = [p for p in self.people if p.role == "nonoperator"]
        self.ops = [p for p in self.people if p.role == "operator"]
        # safety (Fig. 1a): everybody is an obstacle; collaboration (Fig. 1b, c): only the non-operators are
        self.obstacle_rows = None if self.safety else [i for i, p in enumerate(self.people) if p.role == "nonoperator"]
        self.steps = int(round(max_time_s / dt))
        self.r_active = np.zeros(self.steps, bool)
        self.r_wait = np.zeros(self.steps, bool)
        self.h_active = np.zeros((self.steps, max(len(self.people), 1)), bool)
        self.interf = np.zeros(self.steps, bool)
        self.ee_log, self.n_control = np.zeros((self.steps, 3)), 0
        self.ref_gap = np.zeros(self.steps)
        self.truth = self.perceived = None
        self.perceived_ids = None
        self._block = None  # the true poses of the next few steps: (first step, versions, (n, P, 17, 3))
        self.next_percept = 0.0
        self.next_intrusion = self.rng.uniform(3.0, 10.0)
        self.delivered = self.trajectories = self.safe = self.timeouts = self.contacts = 0
        self.closest = math.inf
        self.traj_start, self.traj_min, self.traj_times = 0.0, math.inf, []
        self.phase, self.goal, self.ready_at, self.presenter = "to_pick", PICK, 0.0, None
        self.exchange_until = np.full(len(self.people), -math.inf)
        self.ticks: list | None = None
        if task == "multi_operator":
            self.presenter = self.ops[0]
            self.phase, self.ready_at = "wait_object", self._publish(self.presenter, 0.0)

    def configure(self, *, filter_alpha, mpc, guard: bool, hold_s: float, max_age_s: float, dropout_s: float,
                  dropout_near_m: float, near_m: float) -> None:
        """The controller (Fig. 7's filter, the MPC preset), the obstacle guard, the perception dropouts and the
        safety monitor."""
        filt = None if filter_alpha is None else FirstOrderFilter(alpha=filter_alpha)
        self.robot = SimulatedUR5(dt=self.dt, tau_d=self.tau_d, mpc=JointMPC(mpc_config(mpc)), filter=filt)
        self.guard = bool(guard)
        self.memory = ObstacleMemory(hold_s=hold_s, max_age_s=max_age_s)
        self.dropout_s, self.dropout_near_m = float(dropout_s), float(dropout_near_m)
        self.drop_until = np.full(len(self.people), -math.inf)
        self.drop_armed = np.ones(len(self.people), bool)
        self.monitor = SafetyMonitor(self.dt, near_m=near_m)
        self.next_step_in = self.rng.uniform(1.0, 3.0) if self.task == "safety_step_in" else math.inf

    def _publish(self, op: HandScript, t: float) -> float:
        """An operator holds the marked object up at its task point; the time it is there."""
        k = self.ops.index(op)
        t_ready = op.schedule(t + self.rng.uniform(1.0, 4.0), HANDOVER + [0.05, -0.5 * k, 0.1], 1.2)
        op.hold(t_ready, self.max_time_s)
        return t_ready

    def register(self, registration_s: float) -> None:
        """With a perception hook: tell it the cast, then (when the task has operators) feed it ``registration_s``
        seconds before ``t = 0`` of the operators in a T-pose, everybody else resting (§3.4)."""
        self.ticks = []
        if callable(getattr(self.perception, "start", None)):  # optional: the hook learns the cast (for its metrics)
            self.perception.start(task=self.task, roles=[p.role for p in self.people])
        if self.ops and registration_s > 0:  # the operators register by a T-pose before the task starts (§3.4)
            for tr in np.arange(-float(registration_s), -1e-9, 1.0 / self.perception_hz):
                pose = np.stack([t_pose(p.poses(tr), p.subject) if p.role == "operator" else p.poses(tr)
                                 for p in self.people]).astype(np.float64)
                self.ticks.append({"t": float(tr), "registration": True, **self.perception(float(tr), pose).timings})

    def run(self) -> int:
        """The control steps until the task is done or ``max_time_s``; the number of steps taken."""
        k = 0
        for k in range(self.steps):
            t = k * self.dt
            self.truth = self.true_poses(k, t)
            tick = self.perceive(t)
            if not self.safety:
                self.intrude(t)
            elif self.task == "safety_step_in":
                self.step_in(t)
            ee = self.robot.ee
            at = float(np.linalg.norm(ee - self.goal)) < self.reach_tol_m if self.goal is not None else False
            waiting = False
            if self.safety:
                if self.count_trajectory(t, ee, at):
                    break
            else:
                waiting = self.advance(t, ee, at)
                if self.delivered >= self.n_blocks:
                    break
            self.control(k, t, ee, waiting, tick)
            self.record_activity(k, t)
        return k + 1

    def true_poses(self, k: int, t: float) -> np.ndarray | None:
        """The people's true poses ``(P, 17, 3)`` at step ``k``, computed a perception period at a time (one
        ``guided_poses`` call per person) and again when a script changed."""
        if not self.people:
            return None
        versions = tuple(p.version for p in self.people)
        blk = self._block
        if blk is None or blk[1] != versions or not blk[0] <= k < blk[0] + len(blk[2]):
            n = max(1, int(round(1.0 / (self.perception_hz * self.dt))))
            ts = t + self.dt * np.arange(n)
            blk = self._block = (k, versions, np.stack([p.poses_at(ts) for p in self.people], axis=1))
        return blk[2][k - blk[0]].astype(np.float64)

    def perceive(self, t: float) -> dict | None:
        """At ``perception_hz``: what the robot perceives (truth + noise, or the hook's frame), minus the dropped
        people, into the obstacle memory; the hook's tick."""
        if not (self.people and t >= self.next_percept - 1e-9):
            return None
        self.next_percept = t + 1.0 / self.perception_hz
        tick, stamp = None, t
        joints = self.truth + self.rng.normal(0.0, self.perception_noise_m, self.truth.shape)
        ids, ops = np.arange(len(self.people)), np.array([p.role == "operator" for p in self.people])
        if self.perception is not None:  # the hook replaces truth + noise (the noise drawn all the same)
            pc = self.perception(t, self.truth)
            if pc is None:  # no new frame: the memory ages
                return {"t": t, "registration": False, "frame": False}
            joints, ops = np.asarray(pc.joints, dtype=np.float64), np.asarray(pc.operators, dtype=bool)
            ids = np.arange(len(joints)) if pc.ids is None else np.asarray(pc.ids)
            stamp = t if pc.stamp is None else float(pc.stamp)
            tick = {"t": t, "registration": False, **pc.timings}
        keep = self._kept_rows(t, joints)
        if not self.safety:  # collaboration: only the non-operators are obstacles (the hook's, else the script's)
            keep &= ~ops
        self.perceived, self.perceived_ids = joints[keep], ids[keep]
        if self.guard:
            self.memory.update(stamp, self.perceived, self.perceived_ids)
        return tick

    def _kept_rows(self, t: float, joints: np.ndarray) -> np.ndarray:
        """The perceived rows not dropped: with ``dropout_s`` a person coming within ``dropout_near_m`` of the tool
        vanishes from perception for ``dropout_s`` (its nearest perceived row, within 0.5 m mean joint distance)."""
        keep = np.ones(len(joints), bool)
        if self.dropout_s <= 0 or not len(joints):
            return keep
        ee = self.robot.ee
        centres = np.nanmean(joints, axis=1) if np.isfinite(joints).any() else np.full((len(joints), 3), np.nan)
        for i in range(len(self.people)):
            d = _min_dist(ee, self.truth[i])
            if self.drop_armed[i] and d < self.dropout_near_m:
                self.drop_until[i], self.drop_armed[i] = t + self.dropout_s, False
            elif d > self.dropout_near_m + 0.15:
                self.drop_armed[i] = True
            if t < self.drop_until[i]:
                gap = np.linalg.norm(centres - self.truth[i].mean(axis=0), axis=1)
                gap = np.where(np.isfinite(gap), gap, np.inf)
                if gap.min() < 0.5:
                    keep[int(np.argmin(gap))] = False
        return keep

    def step_in(self, t: float) -> None:
        """``safety_step_in``: the person darts a hand into the path 0.15 m ahead of the moving tool (0.45 s),
        holds it there, withdraws, and waits 2-5 s."""
        h = self.people[0]
        if t < self.next_step_in or h.free_at > t or not self.robot.moving():
            return
        v = jacobian(self.robot.q)[:3] @ self.robot.qdot  # the tool's velocity
        aim = self.robot.ee + 0.15 * v / max(float(np.linalg.norm(v)), 1e-9)
        lo, hi = h.reach_points.min(axis=0), h.reach_points.max(axis=0)
        aim = np.clip(aim, lo, hi)
        back = h.hold(h.schedule(t, aim, 0.45), self.rng.uniform(1.0, 2.0))
        self.next_step_in = h.schedule(back, h.rest, 0.8) + self.rng.uniform(2.0, 5.0)

    def intrude(self, t: float) -> None:
        """A non-operator reaches into the workspace now and then."""
        rng = self.rng
        for p in self.nonops:
            if t >= self.next_intrusion and p.free_at <= t:
                tgt = p.reach_points[rng.integers(len(p.reach_points))] + rng.normal(0.0, 0.03, 3)
                t1 = p.hold(p.schedule(t, tgt, rng.uniform(1.0, 1.6)), rng.uniform(1.0, 4.0))
                self.next_intrusion = p.schedule(t1, p.rest, rng.uniform(1.0, 1.6)) + rng.uniform(6.0, 15.0)

    def count_trajectory(self, t: float, ee: np.ndarray, at: bool) -> bool:
        """Safety tasks: close the trajectory when its goal is reached or it timed out, and turn back; True when
        ``n_trajectories`` are done."""
        self.traj_min = min(self.traj_min, _min_dist(ee, self.truth))
        if at or t - self.traj_start > self.timeout_s:
            self.safe += int(at and self.traj_min >= self.contact_m)
            self.timeouts += int(not at)
            if at:
                self.traj_times.append(t - self.traj_start)
            self.contacts += int(self.traj_min < self.contact_m)
            self.closest = min(self.closest, self.traj_min)
            self.trajectories += 1
            self.traj_start, self.traj_min = t, math.inf
            self.goal = PICK if self.goal is PLACE else PLACE
            if self.trajectories >= self.n_trajectories:
                return True
        return False

    def advance(self, t: float, ee: np.ndarray, at: bool) -> bool:
        """Collaboration tasks: the task's next phase (pick, place, hand-over, the operators' task points);
        whether the robot waits for a person."""
        rng, waiting = self.rng, False
        if self.phase == "to_pick" and at:
            self.phase, self.goal = ("to_place", PLACE) if self.task == "autonomous" else ("to_handover", HANDOVER)
        elif self.phase == "to_place" and at:
            self.delivered += 1
            self.phase, self.goal = "to_pick", PICK
        elif self.phase == "to_handover" and at:  # the operator comes, takes the block, puts it away
            op = self.ops[0]
            t1 = op.hold(op.schedule(t + rng.uniform(0.5, 2.0), HANDOVER + [0.05, 0.0, 0.0], 1.2), 0.5)
            op.hold(op.schedule(t1, op.rest, 1.2), rng.uniform(2.0, 5.0))
            self.phase, self.ready_at = "wait_take", t1
        elif self.phase == "wait_take":
            waiting = t < self.ready_at
            if not waiting:
                self.delivered += 1
                self.phase, self.goal = "to_pick", PICK
        elif self.phase == "wait_object":
            waiting = t < self.ready_at
            if not waiting:
                self.phase = "to_object"
        self.fetch_object(t, ee, at)
        return waiting

    def fetch_object(self, t: float, ee: np.ndarray, at: bool) -> None:
        """Multi-operator: follow the presented object, take it from the hand, put it in the basket."""
        presenter = self.presenter
        if self.phase == "to_object":  # Eqs. 14-15: the object's pose from its marker, seen by the tool camera
            self.goal = presenter.hand(t) + np.array([0.0, 0.0, 0.05])
            if float(np.linalg.norm(ee - self.goal)) < 1.5 * self.reach_tol_m:
                presenter.interrupt(t)
                presenter.schedule(t + 0.3, presenter.rest, 1.2)
                self.phase, self.goal = "to_basket", BASKET
        elif self.phase == "to_basket" and at:
            self.delivered += 1
            self.presenter = self.ops[self.delivered % len(self.ops)]
            self.phase, self.ready_at, self.goal = "wait_object", self._publish(self.presenter, t), None

    def control(self, k: int, t: float, ee: np.ndarray, waiting: bool, tick: dict | None) -> None:
        """The robot's step toward the goal (or holding still), with the guarded obstacles, or a protective stop
        when perception is stale; on a perception tick its time and the end-to-end latency."""
        idle = waiting or self.goal is None
        obstacles = self.memory.obstacles(t) if self.guard else self.perceived
        stop = self.guard and bool(self.people) and self.memory.stale(t)
        c0 = time.perf_counter()
        self.robot.step(ee if idle else self.goal, obstacles, stop=stop)
        if tick is not None:  # frame -> people (the hook's total) -> robot command (this step)
            tick["control_ms"] = 1e3 * (time.perf_counter() - c0)
            tick["latency_ms"] = tick.get("total", 0.0) + tick["control_ms"]
            self.ticks.append(tick)
        self.r_active[k], self.r_wait[k] = not idle, idle
        self.ee_log[k], self.n_control = self.robot.ee, k + 1
        self.ref_gap[k] = float(np.linalg.norm(self.ee_log[k] - fk(self.robot.q_ref_raw)[:3, 3]))

    def exchanging(self) -> HandScript | None:
        """The operator the robot exchanges an object with now (hand-over, taking the held object), if any."""
        if self.task == "operator_nonoperator" and self.phase == "wait_take":
            return self.ops[0]
        if self.task == "multi_operator" and self.phase in ("wait_object", "to_object"):
            return self.presenter
        return None

    def record_activity(self, k: int, t: float) -> None:
        """Who is active at step ``k`` (after the robot's step), whether a non-operator interferes, and the safety
        monitor's step over the guarded people (everyone but an operator exchanging an object, for 2 s after)."""
        ee = self.robot.ee
        for i, p in enumerate(self.people):
            inside = _min_dist(ee, self.truth[i]) < self.tau_d
            # an operator is active while working on the task; a non-operator only while interfering (§5.6.4)
            self.h_active[k, i] = (p.busy(t) or inside) if p.role == "operator" else (inside and self.r_active[k])
            self.interf[k] |= p.role == "nonoperator" and inside and self.r_active[k]
        if self.people:
            ex = self.exchanging()
            if ex is not None:
                self.exchange_until[self.people.index(ex)] = t + 2.0
            self.monitor.update(self.truth, t > self.exchange_until, self.robot.q)

    def metrics(self, n: int) -> dict:
        """The trial's metrics over its first ``n`` steps (module docstring)."""
        dt, robot = self.dt, self.robot
        metrics: dict = {"duration_s": n * dt}
        if self.safety:
            metrics.update(safety_rate=self.safe / max(self.trajectories, 1), trajectories=self.trajectories,
                           timeouts=self.timeouts, contacts_5cm=self.contacts, closest_m=self.closest,
                           traj_s_mean=float(np.mean(self.traj_times)) if self.traj_times else None)
        else:
            ha = self.h_active[:n]
            metrics.update(effectiveness=self.delivered / self.n_blocks, efficiency_s=n * dt,
                           h_idle=float(1.0 - ha.mean()), r_idle=float(self.r_wait[:n].mean()),
                           c_act=float((self.r_active[:n] & ha.any(axis=1)).mean()),
                           i_del=float(self.interf[:n].mean()))
        metrics.update(self.monitor.metrics())
        c = self.n_control  # the last step may end the trial before the robot's step
        metrics.update(_smoothness(self.ee_log[:c], self.ref_gap[:c], self.r_active[:c], dt))
        metrics.update(solve_ms_mean=1e3 * robot.solve_s / max(robot.n_steps - robot.n_stopped, 1),
                       unreachable_steps=robot.n_unreachable, not_converged_steps=robot.n_not_converged,
                       stopped_steps=robot.n_stopped)
        return metrics


def _smoothness(ee: np.ndarray, ref_gap: np.ndarray, active: np.ndarray, dt: float) -> dict:
    """``jerk_rms``: RMS of the tool's jerk (third finite difference of its positions / dt^3, m/s^3) over the
    trial; ``ref_gap_rms_m``: RMS over the robot's active steps of the distance from the tool to where the IK's
    (unfiltered) joint reference puts it — the lag of the filter + MPC behind the chain's own reference."""
    jerk = np.diff(ee, n=3, axis=0) / dt**3 if len(ee) > 3 else np.zeros((1, 3))
    gap = ref_gap[active] if active.any() else np.zeros(1)
    return {"jerk_rms": float(np.sqrt(np.mean(np.sum(jerk**2, axis=1)))),
            "ref_gap_rms_m": float(np.sqrt(np.mean(gap**2)))}
