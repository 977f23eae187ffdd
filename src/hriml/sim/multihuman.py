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
        from hriml.robot.mpc import JointMPC, MPCConfig
        from hriml.robot.targets import TargetGenerator
        from hriml.robot.ur5 import MAX_REACH, fk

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
        from hriml.robot.mpc import SolverNotConverged, safe_stop
        from hriml.robot.ur5 import UnreachableError, ik_position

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
    rng = np.random.default_rng(np.random.SeedSequence([seed, TASKS.index(task)]))
    wall0 = time.perf_counter()
    robot = SimulatedUR5(dt=dt, tau_d=tau_d)
    people = _people(task, seed, rng, max_time_s)
    nonops = [p for p in people if p.role == "nonoperator"]
    ops = [p for p in people if p.role == "operator"]
    # safety (Fig. 1a): everybody is an obstacle; collaboration (Fig. 1b, c): only the non-operators are
    obstacle_rows = None if task.startswith("safety") else [i for i, p in enumerate(people) if p.role == "nonoperator"]
    steps = int(round(max_time_s / dt))
    r_active = np.zeros(steps, bool)
    r_wait = np.zeros(steps, bool)
    h_active = np.zeros((steps, max(len(people), 1)), bool)
    interf = np.zeros(steps, bool)
    truth = perceived = None
    next_percept = 0.0
    next_intrusion = rng.uniform(3.0, 10.0)
    delivered = trajectories = safe = timeouts = contacts = 0
    closest = math.inf
    traj_start, traj_min = 0.0, math.inf
    phase, goal, ready_at, presenter = "to_pick", PICK, 0.0, None

    def publish(op: HandScript, t: float) -> float:  # an operator holds the marked object up at its task point
        k = ops.index(op)
        t_ready = op.schedule(t + rng.uniform(1.0, 4.0), HANDOVER + [0.05, -0.5 * k, 0.1], 1.2)
        op.hold(t_ready, max_time_s)
        return t_ready

    if task == "multi_operator":
        presenter = ops[0]
        phase, ready_at = "wait_object", publish(presenter, 0.0)
    ticks: list | None = None
    if perception is not None:
        ticks = []
        if callable(getattr(perception, "start", None)):  # optional: the hook learns the cast (for its metrics)
            perception.start(task=task, roles=[p.role for p in people])
        if ops and registration_s > 0:  # the operators register by a T-pose before the task starts (§3.4)
            for tr in np.arange(-float(registration_s), -1e-9, 1.0 / perception_hz):
                pose = np.stack([t_pose(p.poses(tr), p.subject) if p.role == "operator" else p.poses(tr)
                                 for p in people]).astype(np.float64)
                ticks.append({"t": float(tr), "registration": True, **perception(float(tr), pose).timings})
    k = 0
    for k in range(steps):
        t = k * dt
        tick = None
        if people and t >= next_percept - 1e-9:  # perception at perception_hz; truth for the metrics
            truth = np.stack([p.poses(t) for p in people]).astype(np.float64)
            perceived = truth + rng.normal(0.0, perception_noise_m, truth.shape)
            if perception is not None:  # the hook replaces truth + noise (the noise drawn all the same)
                pc = perception(t, truth)
                perceived = np.asarray(pc.joints, dtype=np.float64)
                if not task.startswith("safety"):  # only the non-operators it identified are obstacles
                    perceived = perceived[~np.asarray(pc.operators, dtype=bool)]
                tick = {"t": t, "registration": False, **pc.timings}
            elif obstacle_rows is not None:  # in collaboration the operators are partners, not obstacles
                perceived = perceived[obstacle_rows]
            next_percept = t + 1.0 / perception_hz
        if not task.startswith("safety"):
            for p in nonops:  # a non-operator reaches into the workspace now and then
                if t >= next_intrusion and p.free_at <= t:
                    tgt = p.reach_points[rng.integers(len(p.reach_points))] + rng.normal(0.0, 0.03, 3)
                    t1 = p.hold(p.schedule(t, tgt, rng.uniform(1.0, 1.6)), rng.uniform(1.0, 4.0))
                    next_intrusion = p.schedule(t1, p.rest, rng.uniform(1.0, 1.6)) + rng.uniform(6.0, 15.0)
        ee = robot.ee
        at = float(np.linalg.norm(ee - goal)) < reach_tol_m if goal is not None else False
        waiting = False
        if task.startswith("safety"):
            traj_min = min(traj_min, _min_dist(ee, truth))
            if at or t - traj_start > timeout_s:
                safe += int(at and traj_min >= contact_m)
                timeouts += int(not at)
                contacts += int(traj_min < contact_m)
                closest = min(closest, traj_min)
                trajectories += 1
                traj_start, traj_min = t, math.inf
                goal = PICK if goal is PLACE else PLACE
                if trajectories >= n_trajectories:
                    break
        elif phase == "to_pick" and at:
            phase, goal = ("to_place", PLACE) if task == "autonomous" else ("to_handover", HANDOVER)
        elif phase == "to_place" and at:
            delivered += 1
            phase, goal = "to_pick", PICK
        elif phase == "to_handover" and at:  # the operator comes, takes the block, puts it away
            op = ops[0]
            t1 = op.hold(op.schedule(t + rng.uniform(0.5, 2.0), HANDOVER + [0.05, 0.0, 0.0], 1.2), 0.5)
            op.hold(op.schedule(t1, op.rest, 1.2), rng.uniform(2.0, 5.0))
            phase, ready_at = "wait_take", t1
        elif phase == "wait_take":
            waiting = t < ready_at
            if not waiting:
                delivered += 1
                phase, goal = "to_pick", PICK
        elif phase == "wait_object":
            waiting = t < ready_at
            if not waiting:
                phase = "to_object"
        if phase == "to_object":  # Eqs. 14-15: the object's pose from its marker, seen by the tool camera
            goal = presenter.hand(t) + np.array([0.0, 0.0, 0.05])
            if float(np.linalg.norm(ee - goal)) < 1.5 * reach_tol_m:
                presenter.interrupt(t)
                presenter.schedule(t + 0.3, presenter.rest, 1.2)
                phase, goal = "to_basket", BASKET
        elif phase == "to_basket" and at:
            delivered += 1
            presenter = ops[delivered % len(ops)]
            phase, ready_at, goal = "wait_object", publish(presenter, t), None
        if not task.startswith("safety") and delivered >= n_blocks:
            break
        if tick is None:
            robot.step(ee if (waiting or goal is None) else goal, perceived)
        else:  # frame -> people (the hook's total) -> robot command (this step)
            c0 = time.perf_counter()
            robot.step(ee if (waiting or goal is None) else goal, perceived)
            tick["control_ms"] = 1e3 * (time.perf_counter() - c0)
            tick["latency_ms"] = tick.get("total", 0.0) + tick["control_ms"]
            ticks.append(tick)
        r_active[k], r_wait[k] = not (waiting or goal is None), waiting or goal is None
        ee = robot.ee
        for i, p in enumerate(people):
            inside = _min_dist(ee, truth[i]) < tau_d
            # an operator is active while working on the task; a non-operator only while interfering (§5.6.4)
            h_active[k, i] = (p.busy(t) or inside) if p.role == "operator" else (inside and r_active[k])
            interf[k] |= p.role == "nonoperator" and inside and r_active[k]
    n = k + 1
    metrics: dict = {"duration_s": n * dt}
    if task.startswith("safety"):
        metrics.update(safety_rate=safe / max(trajectories, 1), trajectories=trajectories, timeouts=timeouts,
                       contacts=contacts, closest_m=closest)
    else:
        ha = h_active[:n]
        metrics.update(effectiveness=delivered / n_blocks, efficiency_s=n * dt, h_idle=float(1.0 - ha.mean()),
                       r_idle=float(r_wait[:n].mean()), c_act=float((r_active[:n] & ha.any(axis=1)).mean()),
                       i_del=float(interf[:n].mean()))
    metrics.update(solve_ms_mean=1e3 * robot.solve_s / max(robot.n_steps, 1),
                   unreachable_steps=robot.n_unreachable, not_converged_steps=robot.n_not_converged)
    return TrialResult(task, seed, metrics, time.perf_counter() - wall0, ticks)


# ------------------------------------------------------------------------------------------ Table V

ROWS = {"autonomous": "Autonomous", "operator_nonoperator": "An operator & a non-operator",
        "multi_operator": "Multi-operator"}
SEED_TABLE_V = {"autonomous": (1, 208, 0.62, 0.0, 0.38, 0.38),
                "operator_nonoperator": (1, 258, 0.57, 0.15, 0.28, 0.20),
                "multi_operator": (1, 210, 0.44, 0.31, 0.25, 0.0)}
SEED_SAFETY = {"safety_static": 0.96, "safety_dynamic": 0.90}


def table_v(seeds=(0, 1, 2), n_blocks: int = 6, n_trajectories: int = 20, progress=None, **kw):
    """Table V (team metrics, mean and SD over ``seeds``) and the safety rates, as two DataFrames."""
    import pandas as pd

    rows, safety = [], []
    for task in TASKS:
        res = []
        for s in seeds:
            r = run_task(task, seed=s, n_blocks=n_blocks, n_trajectories=n_trajectories, **kw)
            res.append(r)
            if progress:
                progress(f"{task} seed {s}: {r.metrics} ({r.seconds:.1f} s)")
        m = pd.DataFrame([r.metrics for r in res])
        if task.startswith("safety"):
            safety.append({"trial": task.replace("safety_", ""), "safety_rate": m["safety_rate"].mean(),
                           "sd": m["safety_rate"].std(ddof=1) if len(m) > 1 else 0.0,
                           "trajectories": int(m["trajectories"].sum()), "timeouts": int(m["timeouts"].sum()),
                           "contacts": int(m["contacts"].sum()), "closest_m": float(m["closest_m"].min()),
                           "seed_paper": SEED_SAFETY[task],
                           "seeds": len(seeds)})
            continue
        row = {"trial": ROWS[task]}
        for key in ("effectiveness", "efficiency_s", "h_idle", "r_idle", "c_act", "i_del"):
            row[key] = m[key].mean()
            row[key + "_sd"] = m[key].std(ddof=1) if len(m) > 1 else 0.0
        row.update({"seeds": len(seeds), "solve_ms_mean": m["solve_ms_mean"].mean(),
                    "not_converged_steps": int(m["not_converged_steps"].sum())})
        rows.append(row)
    return pd.DataFrame(rows), pd.DataFrame(safety)


def main(argv=None) -> int:
    """``python -m hriml.sim.multihuman [--seeds 0 1 2] [--out experiments/multihuman]``: Table V + safety."""
    import argparse
    import sys
    from pathlib import Path

    from hriml.sim.report import write_table

    ap = argparse.ArgumentParser(prog="python -m hriml.sim.multihuman", description=main.__doc__)
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    ap.add_argument("--blocks", type=int, default=6)
    ap.add_argument("--trajectories", type=int, default=20)
    ap.add_argument("--out", type=Path, default=Path("experiments/multihuman"))
    a = ap.parse_args(argv)
    tv, sf = table_v(a.seeds, a.blocks, a.trajectories, progress=lambda s: print(s, flush=True))
    seed_rows = [{"trial": ROWS[k], "effectiveness": v[0], "efficiency_s": v[1], "h_idle": v[2], "r_idle": v[3],
                  "c_act": v[4], "i_del": v[5]} for k, v in SEED_TABLE_V.items()]
    import pandas as pd

    write_table(tv, a.out, "table5", "Multi-human tasks: team metrics (seed 002 Table V layout)",
                [f"mean (and SD) over seeds {a.seeds}, {a.blocks} blocks per trial; shares of the trial's duration",
                 "command: python -m hriml.sim.multihuman " + " ".join(sys.argv[1:] if argv is None else argv)])
    write_table(pd.DataFrame(seed_rows), a.out, "table5_seed", "Seed 002 Table V as printed (for comparison)")
    write_table(sf, a.out, "safety", "Multi-human safety: share of safe robot trajectories (seed 002 §5.6.3)",
                [f"{a.trajectories} trajectories per seed; safe = goal reached within the timeout and never closer "
                 "than 5 cm to a joint"])
    print((a.out / "table5.md").read_text())
    print((a.out / "safety.md").read_text())
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
