"""The multi-human tasks of the context-aware MHRI seed (``../shared/seeds/002_4aff0bbf65384545.txt`` §2.1,
Fig. 1, §5.6, Table V), simulated with a UR5 under the seed's controller.

The robot (:class:`SimulatedUR5`): each 20 ms control step the task goal becomes a target through the
potential field of Eqs. 10-13 (attraction to the goal, repulsion from every joint of every person closer
than ``tau_d``) clamped to the workspace, the target becomes joint references by the UR5's inverse
kinematics (nearest solution), and the joint-space MPC of Eqs. 16-22 (PANOC + augmented Lagrangian) gives
the joint accelerations, integrated exactly (the double integrator of Eq. 17). A solver that does not
converge never sends its command: the robot brakes (``safe_stop``) and the step is counted.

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
    trajectories / trajectories (seed: 96 % static, 90 % dynamic).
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
from hriml.robot.mpc import JointMPC, MPCConfig, SolverNotConverged, safe_stop
from hriml.robot.targets import TargetGenerator
from hriml.robot.ur5 import MAX_REACH, UnreachableError, fk, ik_position

__all__ = ["SimulatedUR5", "HandScript", "TASKS", "run_task", "TrialResult", "Percept", "t_pose"]

TASKS = ("safety_static", "safety_dynamic", "autonomous", "operator_nonoperator", "multi_operator")

# scene (the robot_base frame, z up, metres): the UR5 stands on a table 0.8 m high, the people on the floor
# facing it across the table (along -x); pick, place and hand-over points above the table top
PICK = np.array([0.40, -0.40, 0.20])
PLACE = np.array([0.40, 0.40, 0.20])
HANDOVER = np.array([0.45, 0.20, 0.30])
BASKET = np.array([0.30, -0.40, 0.25])
HOME_Q = np.array([0.0, -1.9, 1.9, -1.571, -1.571, 0.0])  # tool down above the table
BASE_HEIGHT = 0.8  # the robot base above the people's floor


# ------------------------------------------------------------------------------------------ the robot

class SimulatedUR5:
    """A UR5 whose end effector is driven toward a goal by the seed's controller (see the module docstring).

    ``step(goal, people)`` advances one control period ``dt`` and returns the end-effector position
    (``robot_base`` frame = world). ``people``: perceived joints ``(P, J, 3)`` (NaN = missing).
    """

    def __init__(self, q0=HOME_Q, dt: float = 0.02, tau_d: float = 0.30, delta: float = 0.6, mpc=None,
                 targets=None):
        self._fk = fk
        self.dt = float(dt)
        self.q = np.array(q0, dtype=np.float64)
        self.qdot = np.zeros(6)
        self.q_ref = self.q.copy()
        self.mpc = mpc or JointMPC(MPCConfig())
        self.targets = targets or TargetGenerator(tau_d=tau_d, delta=delta, R=MAX_REACH)
        self.tau_d = float(tau_d)
        self.n_unreachable = 0
        self.n_not_converged = 0
        self.solve_s = 0.0
        self.n_steps = 0

    @property
    def ee(self) -> np.ndarray:
        return self._fk(self.q)[:3, 3].copy()

    def step(self, goal: np.ndarray, people: np.ndarray | None) -> np.ndarray:
        ee = self.ee
        target = self.targets.step(ee, goal, people)
        try:
            self.q_ref = ik_position(target, q_ref=self.q)
        except UnreachableError:
            self.n_unreachable += 1  # keep the previous joint reference: never command a wrong pose
        t0 = time.perf_counter()
        try:
            u = self.mpc.step(self.q, self.qdot, self.q_ref)
        except SolverNotConverged:
            self.n_not_converged += 1
            u = safe_stop(self.qdot, self.mpc.config.qddot_max, self.dt)
        self.solve_s += time.perf_counter() - t0
        self.n_steps += 1
        dt = self.dt
        self.q = self.q + self.qdot * dt + 0.5 * u * dt * dt  # Eq. 18, exact for constant u
        self.qdot = self.qdot + u * dt
        return self.ee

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

    def schedule(self, t0: float, p, duration: float, active: bool = True) -> float:
        """Append a move to ``p`` starting no earlier than ``t0`` (and the end of the queue); its end time."""
        start = max(float(t0), self.free_at)
        p = np.asarray(p, dtype=np.float64)
        self.moves.append((start, start + duration, self.last.copy(), p, active))
        self.free_at, self.last = start + duration, p
        return start + duration

    def hold(self, t0: float, duration: float, active: bool = True) -> float:
        return self.schedule(t0, self.last, duration, active)

    def interrupt(self, t: float) -> None:
        """Stop whatever the hand does at ``t`` (it stays where it is) and forget the rest of the queue."""
        here = self.hand(t)
        self.moves = [m for m in self.moves if m[1] <= t]
        self.moves.append((t, t, here, here, False))
        self.free_at, self.last = t, here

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
        return guided_poses(self.hand(t)[None] + self._lift, np.array([t]), subject=self.subject,
                            stance=self.stance, layout="INHARD17", seed=self.seed, look_at=(0.0, 0.0))[0] - self._lift


# ------------------------------------------------------------------------------------------ trials

@dataclass
class TrialResult:
    task: str
    seed: int
    metrics: dict
    seconds: float
    ticks: list | None = None  # with a perception hook: one dict per perception tick (see the module doc)


@dataclass
class Percept:
    """What a perception hook returns for one tick: ``joints (P', J, 3)`` (``robot_base``, NaN = missing),
    ``operators (P',)`` bool (identified operators), ``timings`` ms per stage (``"total"``: frame to people)."""

    joints: np.ndarray
    operators: np.ndarray
    timings: dict = field(default_factory=dict)


def _min_dist(ee: np.ndarray, joints: np.ndarray | None) -> float:
    if joints is None or not joints.size:
        return math.inf
    d = np.linalg.norm(joints.reshape(-1, 3) - ee, axis=1)
    d = d[np.isfinite(d)]
    return float(d.min()) if len(d) else math.inf


def _people(task: str, seed: int, rng, max_time_s: float) -> list[HandScript]:
    if task.startswith("safety"):
        mid = 0.5 * (PICK + PLACE) - np.array([0.0, 0.0, 0.05])  # a hand on the path, just below the tool
        sweep = np.array([mid + [0.05, -0.2, 0.0], mid + [0.05, 0.2, 0.0]])
        pts = np.array([mid]) if task == "safety_static" else sweep
        h = HandScript("obstacle", "nonoperator", rest=mid + np.array([0.30, 0.0, 0.0]), reach_points=pts,
                       seed=seed)
        if task == "safety_static":  # the hand rests in the middle of the robot's path (§5.6.3)
            h.hold(h.schedule(0.0, mid + rng.normal(0.0, 0.01, 3), 1.0), max_time_s)
        else:  # the hand moves into the path at random places and times, pauses, moves on or withdraws
            t = rng.uniform(0.0, 2.0)
            while t < max_time_s:
                on_path = sweep[0] + rng.uniform(0.0, 1.0) * (sweep[1] - sweep[0]) + rng.normal(0.0, 0.02, 3)
                t = h.hold(h.schedule(t, on_path, rng.uniform(0.6, 1.2)), rng.uniform(0.3, 1.5))
                if rng.random() < 0.5:
                    t = h.hold(h.schedule(t, h.rest, rng.uniform(0.6, 1.2)), rng.uniform(0.5, 3.0))
        return [h]
    n_ops = {"autonomous": 0, "operator_nonoperator": 1, "multi_operator": 2}[task]
    people = [HandScript(f"operator{i + 1}", "operator", rest=np.array([0.80, 0.15 - 0.5 * i, 0.15]),
                         reach_points=np.array([HANDOVER + [0.05, -0.5 * i, 0.0], HANDOVER + [0.05, -0.5 * i, 0.1]]),
                         seed=seed + 10 + i, subject_index=1 + i) for i in range(n_ops)]
    if task != "multi_operator":
        people.append(HandScript("nonoperator", "nonoperator", rest=np.array([0.80, -0.05, 0.15]),
                                 reach_points=np.array([[0.45, -0.05, 0.30], [0.50, 0.0, 0.35]]),
                                 seed=seed + 20, subject_index=4))
    return people


def run_task(task: str, seed: int = 0, n_blocks: int = 6, n_trajectories: int = 10, dt: float = 0.02,
             perception_hz: float = 10.0, perception_noise_m: float = 0.02, tau_d: float = 0.30,
             contact_m: float = 0.05, timeout_s: float = 20.0, max_time_s: float = 600.0,
             reach_tol_m: float = 0.02, perception=None, registration_s: float = 2.0) -> TrialResult:
    """One trial of ``task`` (see :data:`TASKS`); metrics as in the module docstring.

    ``perception``: ``None`` (truth + Gaussian noise) or a hook ``perception(t, truth) -> Percept``; with a hook,
    ``registration_s`` seconds of T-pose registration first when the task has operators (module docstring).
    """
    if task not in TASKS:
        raise ValueError(f"task {task!r}: expected one of {list(TASKS)}")
    wall0 = time.perf_counter()
    trial = _Trial(task, seed, n_blocks=n_blocks, n_trajectories=n_trajectories, dt=dt, perception_hz=perception_hz,
                   perception_noise_m=perception_noise_m, tau_d=tau_d, contact_m=contact_m, timeout_s=timeout_s,
                   max_time_s=max_time_s, reach_tol_m=reach_tol_m, perception=perception)
    if perception is not None:
        trial.register(registration_s)
    n = trial.run()
    return TrialResult(task, seed, trial.metrics(n), time.perf_counter() - wall0, trial.ticks)


class _Trial:
    """One trial of :func:`run_task` as named steps: the cast and the robot, the registration, and per control step
    perception, the non-operators' intrusions, the task's progress, the robot's step and the activity bookkeeping.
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
        self.robot = SimulatedUR5(dt=dt, tau_d=tau_d)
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
        self.truth = self.perceived = None
        self.next_percept = 0.0
        self.next_intrusion = self.rng.uniform(3.0, 10.0)
        self.delivered = self.trajectories = self.safe = self.timeouts = self.contacts = 0
        self.closest = math.inf
        self.traj_start, self.traj_min = 0.0, math.inf
        self.phase, self.goal, self.ready_at, self.presenter = "to_pick", PICK, 0.0, None
        self.ticks: list | None = None
        if task == "multi_operator":
            self.presenter = self.ops[0]
            self.phase, self.ready_at = "wait_object", self._publish(self.presenter, 0.0)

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
            tick = self.perceive(t)
            if not self.safety:
                self.intrude(t)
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
            self.control(k, ee, waiting, tick)
            self.record_activity(k, t)
        return k + 1

    def perceive(self, t: float) -> dict | None:
        """At ``perception_hz``: the true poses (for the metrics) and what the robot perceives; the hook's tick."""
        if not (self.people and t >= self.next_percept - 1e-9):
            return None
        tick = None
        self.truth = np.stack([p.poses(t) for p in self.people]).astype(np.float64)
        self.perceived = self.truth + self.rng.normal(0.0, self.perception_noise_m, self.truth.shape)
        if self.perception is not None:  # the hook replaces truth + noise (the noise drawn all the same)
            pc = self.perception(t, self.truth)
            self.perceived = np.asarray(pc.joints, dtype=np.float64)
            if not self.safety:  # only the non-operators it identified are obstacles
                self.perceived = self.perceived[~np.asarray(pc.operators, dtype=bool)]
            tick = {"t": t, "registration": False, **pc.timings}
        elif self.obstacle_rows is not None:  # in collaboration the operators are partners, not obstacles
            self.perceived = self.perceived[self.obstacle_rows]
        self.next_percept = t + 1.0 / self.perception_hz
        return tick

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

    def control(self, k: int, ee: np.ndarray, waiting: bool, tick: dict | None) -> None:
        """The robot's step toward the goal (or holding still); on a perception tick its time and the end-to-end
        latency."""
        idle = waiting or self.goal is None
        if tick is None:
            self.robot.step(ee if idle else self.goal, self.perceived)
        else:  # frame -> people (the hook's total) -> robot command (this step)
            c0 = time.perf_counter()
            self.robot.step(ee if idle else self.goal, self.perceived)
            tick["control_ms"] = 1e3 * (time.perf_counter() - c0)
            tick["latency_ms"] = tick.get("total", 0.0) + tick["control_ms"]
            self.ticks.append(tick)
        self.r_active[k], self.r_wait[k] = not idle, idle

    def record_activity(self, k: int, t: float) -> None:
        """Who is active at step ``k`` (after the robot's step) and whether a non-operator interferes."""
        ee = self.robot.ee
        for i, p in enumerate(self.people):
            inside = _min_dist(ee, self.truth[i]) < self.tau_d
            # an operator is active while working on the task; a non-operator only while interfering (§5.6.4)
            self.h_active[k, i] = (p.busy(t) or inside) if p.role == "operator" else (inside and self.r_active[k])
            self.interf[k] |= p.role == "nonoperator" and inside and self.r_active[k]

    def metrics(self, n: int) -> dict:
        """The trial's metrics over its first ``n`` steps (module docstring)."""
        dt, robot = self.dt, self.robot
        metrics: dict = {"duration_s": n * dt}
        if self.safety:
            metrics.update(safety_rate=self.safe / max(self.trajectories, 1), trajectories=self.trajectories,
                           timeouts=self.timeouts, contacts=self.contacts, closest_m=self.closest)
        else:
            ha = self.h_active[:n]
            metrics.update(effectiveness=self.delivered / self.n_blocks, efficiency_s=n * dt,
                           h_idle=float(1.0 - ha.mean()), r_idle=float(self.r_wait[:n].mean()),
                           c_act=float((self.r_active[:n] & ha.any(axis=1)).mean()),
                           i_del=float(self.interf[:n].mean()))
        metrics.update(solve_ms_mean=1e3 * robot.solve_s / max(robot.n_steps, 1),
                       unreachable_steps=robot.n_unreachable, not_converged_steps=robot.n_not_converged)
        return metrics
