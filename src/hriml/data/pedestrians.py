"""Ground-truth 2D people motion for seed 003 (people tracking and QTC pass-by encounters).

Two generators, both seeded and in the ``world`` frame (x, y in metres on the floor, z up, yaw
counter-clockwise from +x):

* :func:`make_office_scene` -- the stand-in for the seed's proof of concept (§III, Figs. 1 and 7: a robot in
  an open office observing people around the kitchen area). People walk between points of interest (desks,
  kitchen, doors, printer), pause there, sit at desks for a while, leave through a door and come back; the
  robot drives around the aisles. The seed gives no figures for any of this: every number below is an
  assumption, chosen from the pedestrian literature where one exists, and listed in ``OfficeScene.meta``.
* :func:`make_passby` -- the seed's pass-by encounter in a corridor (§III): two agents approach head-on and
  the circumventing one(s) step to one side, the circumvention starting early, mid or late (500 ms apart,
  §III-A). ``kind='human_human'`` stands for the motion-capture data the seed's HMMs were trained on (two
  humans, both circumvent); ``kind='robot_human'`` for the seed's own trial (the robot drives straight, the
  human circumvents it).

Side convention (QTC_C21, §II-C and Fig. 8): ``side='left'`` means the circumventing agent steps to the left
of its own heading, which makes QTC's ``c`` (and ``d`` for a circumventing ``l``) ``-``; ``'right'`` gives
``+``. With ``k`` heading +x, left is +y.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from hriml.data.synthetic import minimum_jerk

__all__ = [
    "WALKING",
    "STANDING",
    "SITTING",
    "POSTURES",
    "OfficeScene",
    "PassBy",
    "PASSBY_SIDES",
    "PASSBY_TIMINGS",
    "PASSBY_KINDS",
    "ONSET_LEAD_S",
    "make_office_scene",
    "make_passby",
    "make_passby_set",
]

WALKING, STANDING, SITTING = 0, 1, 2
POSTURES = ("walking", "standing", "sitting")

# ---------------------------------------------------------------------------------------------------------
# Office scene
# ---------------------------------------------------------------------------------------------------------

# Layout (assumption): a 16 m x 10 m open office, x in [0, 16], y in [0, 10]. Two rows of four desks, a
# kitchen area (the seed's Figs. 1 and 7 watch people "in the kitchen area"), two doors and a printer.
# Each desk has a seat (where a person sits) and an approach point in the aisle beside it.
OFFICE_SIZE = (16.0, 10.0)
_DESK_SEATS = np.array([[x, y] for y in (2.0, 8.0) for x in (2.5, 5.5, 8.5, 11.5)])
_KITCHEN = np.array([[14.2, 4.2], [14.8, 5.0], [14.2, 5.8], [13.6, 5.0]])  # spots around a kitchen counter
_DOORS = np.array([[0.3, 5.0], [8.0, 9.7]])
_PRINTER = np.array([[0.8, 1.0]])
# Robot patrol waypoints in the aisles (assumption): a loop around the central aisle plus a detour to the
# kitchen, so that it turns and sees people from varying viewpoints.
_ROBOT_LOOP = np.array([[2.0, 5.0], [7.0, 4.6], [12.5, 5.0], [12.5, 3.6], [7.0, 3.6], [4.0, 5.6],
                        [10.0, 6.4], [13.0, 6.4], [7.0, 5.2]])
# Fixed leg-like clutter (chair and table legs) near desks and the kitchen table (assumption): laser leg
# detectors fire on such things (the false positives of Arras et al. [12] in office data).
_CLUTTER = np.array([[3.0, 2.9], [6.0, 2.9], [9.0, 7.1], [12.0, 7.1], [13.2, 4.3], [13.2, 5.7], [15.4, 3.6],
                     [1.2, 8.8], [5.2, 7.1], [10.8, 2.9]])

WALK_MEAN_SPEED = (1.0, 1.4)  # m/s per walk; typical indoor walking speeds (assumption; Bohannon 1997 ~1.3)
WALK_RAMP_S = 1.0  # s to accelerate from rest / to decelerate to rest (smooth-step ramps; assumption)
MIN_WALK_M = 3.0  # destinations nearer than this are not chosen (no shuffling between kitchen spots)
STEP_LENGTH_M = (0.6, 0.72)  # m per step; step frequency = speed / step length ~ 1.6-2.2 Hz (assumption)
SWAY_AMPLITUDE_M = (0.015, 0.03)  # lateral centre-of-mass sway amplitude while walking (assumption)
SIT_S = (10.0, 40.0)  # seated at a desk (assumption)
STAND_S = (2.0, 10.0)  # standing pause at a point of interest (assumption)
AWAY_S = (5.0, 20.0)  # time out of the room after leaving through a door (assumption)
P_SIT_AT_DESK = 0.7  # sit at a reached desk, else stand there (assumption)
P_LEAVE_AT_DOOR = 0.6  # leave the room at a reached door, else stand there (assumption)
ROBOT_SPEED = (0.3, 0.6)  # m/s per straight leg of the robot (brief; a Scitos G5 indoors)
ROBOT_TURN_RATE = 0.6  # rad/s, turn in place between legs (assumption; non-holonomic base)
ROBOT_PAUSE_S = (0.0, 3.0)  # pause at a waypoint (assumption)


@dataclass
class OfficeScene:
    """People walking in an open office around a driving robot (world frame, metres, seconds).

    ``t``: ``(T,)`` frame times; ``positions``: ``(P, T, 2)`` centre of each person on the floor (NaN where
    absent); ``velocities``: ``(P, T, 2)`` (NaN where absent); ``posture``: ``(P, T)`` int8 codes
    ``WALKING``/``STANDING``/``SITTING`` (-1 where absent); ``present``: ``(P, T)`` bool (False while out of
    the room); ``robot_pose``: ``(T, 3)`` x, y, yaw of the robot base; ``clutter``: ``(M, 2)`` fixed leg-like
    objects; ``pois``: the points of interest by kind; ``walks``: one record per walk (person, start, end,
    length, mean speed); ``meta``: the generator's parameters.
    """

    t: np.ndarray
    positions: np.ndarray
    velocities: np.ndarray
    posture: np.ndarray
    present: np.ndarray
    robot_pose: np.ndarray
    clutter: np.ndarray
    fps: float
    pois: dict = field(default_factory=dict)
    walks: list = field(default_factory=list)
    sits: list = field(default_factory=list)
    meta: dict = field(default_factory=dict)

    @property
    def n_people(self) -> int:
        return self.positions.shape[0]

    def __len__(self) -> int:
        return self.t.shape[0]

    def stats(self) -> dict:
        """The statistics a user checks before trusting the scene.

        Walking speeds (per walk mean, and per frame while walking), walk lengths and durations, seated
        durations, the share of person-frames per posture, occupancy (people in the room, and within the
        robot's 8 m laser range), the closest distance between two people, and the robot's speed and turning.
        """
        speed = np.linalg.norm(self.velocities, axis=-1)
        walking = self.posture == WALKING
        walk_speeds = np.array([w["mean_speed"] for w in self.walks]) if self.walks else np.zeros(0)
        walk_len = np.array([w["length"] for w in self.walks]) if self.walks else np.zeros(0)
        walk_dur = np.array([w["t1"] - w["t0"] for w in self.walks]) if self.walks else np.zeros(0)
        sits = np.array([s["t1"] - s["t0"] for s in self.sits]) if self.sits else np.zeros(0)
        n_pf = max(int(self.present.sum()), 1)
        rel = self.positions - self.robot_pose[None, :, :2]
        near = self.present & (np.linalg.norm(rel, axis=-1) <= 8.0)
        P = self.n_people
        dmin = np.inf
        for i in range(P):
            for j in range(i + 1, P):
                d = np.linalg.norm(self.positions[i] - self.positions[j], axis=-1)
                d = d[np.isfinite(d)]
                if d.size:
                    dmin = min(dmin, float(d.min()))
        rv = np.gradient(self.robot_pose[:, :2], self.t, axis=0)
        rs = np.linalg.norm(rv, axis=-1)
        yaw_rate = np.gradient(np.unwrap(self.robot_pose[:, 2]), self.t)

        def _q(x: np.ndarray) -> dict:
            if x.size == 0:
                return {"n": 0, "mean": float("nan"), "min": float("nan"), "max": float("nan")}
            return {"n": int(x.size), "mean": float(x.mean()), "min": float(x.min()), "max": float(x.max())}

        return {
            "duration_s": float(self.t[-1] - self.t[0]),
            "fps": self.fps,
            "n_people": P,
            "walk_mean_speed_mps": _q(walk_speeds),
            "walking_frame_speed_mps": _q(speed[walking]),
            "walk_length_m": _q(walk_len),
            "walk_duration_s": _q(walk_dur),
            "sit_duration_s": _q(sits),
            "posture_share": {name: float((self.posture == c).sum() / n_pf) for c, name in enumerate(POSTURES)},
            "mean_people_present": float(self.present.sum(0).mean()),
            "mean_people_within_8m_of_robot": float(near.sum(0).mean()),
            "min_person_distance_m": dmin,
            "robot_speed_mps": {"mean_moving": float(rs[rs > 0.05].mean()) if (rs > 0.05).any() else 0.0,
                                "max": float(rs.max())},
            "robot_max_yaw_rate_rps": float(np.abs(yaw_rate).max()),
            "robot_path_length_m": float(np.linalg.norm(np.diff(self.robot_pose[:, :2], axis=0), axis=-1).sum()),
        }


def _check_positive(name: str, value: float) -> None:
    if not np.isfinite(value) or value <= 0:
        raise ValueError(f"{name} must be a positive number, got {value!r}")


def _rng(seed: int | np.random.Generator | None) -> np.random.Generator:
    return seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)


def _smooth_walk(t: np.ndarray, t0: float, length: float, v_cruise: float, ramp: float) -> tuple[np.ndarray, ...]:
    """Arc length, speed and acceleration along a walk of ``length`` m starting at ``t0``: smooth-step speed ramps of
    ``ramp`` s from rest to ``v_cruise`` and back, cruise in between (duration = length / v_cruise + ramp)."""
    dur = length / v_cruise + ramp
    tau = np.clip(t - t0, 0.0, dur)
    # speed(tau) = v * h(tau / ramp) on the way up, v on cruise, v * h((dur - tau) / ramp) on the way down,
    # h(u) = 3u^2 - 2u^3 (smooth step), whose integral is H(u) = u^3 - u^4 / 2 (H(1) = 1/2).
    def H(u):
        u = np.clip(u, 0.0, 1.0)
        return u**3 - 0.5 * u**4

    def h(u):
        u = np.clip(u, 0.0, 1.0)
        return 3 * u**2 - 2 * u**3

    up = v_cruise * ramp * H(tau / ramp)
    cruise = v_cruise * np.clip(tau - ramp, 0.0, dur - 2 * ramp)
    down_u = np.clip((tau - (dur - ramp)) / ramp, 0.0, 1.0)
    down = v_cruise * ramp * (0.5 - H(1.0 - down_u))  # ramp * integral of h(1 - w) for w in [0, down_u]
    s = up + cruise + down
    speed = v_cruise * np.minimum(np.minimum(h(tau / ramp), h((dur - tau) / ramp)), 1.0)
    outside = (t < t0) | (t > t0 + dur)
    speed[outside] = 0.0
    u_up, u_down = tau / ramp, (dur - tau) / ramp
    accel = np.where(u_up < 1.0, v_cruise / ramp * 6 * u_up * (1 - u_up), 0.0)
    accel = np.where(u_down < 1.0, -v_cruise / ramp * 6 * u_down * (1 - u_down), accel)
    accel[outside] = 0.0
    return s, speed, accel


def make_office_scene(
    n_people: int = 6,
    duration_s: float = 120.0,
    seed: int | np.random.Generator | None = 0,
    fps: float = 50.0,
    robot: bool = True,
) -> OfficeScene:
    """People walking between desks, kitchen, doors and a printer in an open office; a robot patrolling.

    Per person (all assumptions; the seed only shows such a scene, §III and Fig. 7): start at a free point of
    interest (desk seat, kitchen spot, printer); repeatedly pick another free one (desks and kitchen spots
    hold one person, reserved until left) and walk there in a straight line (so paths cross) with a mean
    speed drawn from ``WALK_MEAN_SPEED`` (1.0-1.4 m/s; destinations at least ``MIN_WALK_M`` = 3 m away),
    smooth-step speed ramps of ``WALK_RAMP_S`` (at most a quarter of the walk) and a
    lateral gait sway of ``SWAY_AMPLITUDE_M`` whose frequency is half the step frequency (speed / step length
    ~ 2 Hz): the centre of mass moves once to each side per stride of two steps. At a desk: sit for
    ``SIT_S`` (probability ``P_SIT_AT_DESK``), else stand ``STAND_S``; at a door: leave the room for
    ``AWAY_S`` (probability ``P_LEAVE_AT_DOOR``, then re-enter at a random door) else stand; elsewhere stand.
    People do not avoid each other (no social-force model): they may pass through one another at crossings.

    The robot (``robot=True``) patrols ``_ROBOT_LOOP`` from a random waypoint: it turns in place towards the
    next waypoint at ``ROBOT_TURN_RATE`` and drives straight at a speed drawn from ``ROBOT_SPEED``
    (0.3-0.6 m/s) with smooth ramps, pausing ``ROBOT_PAUSE_S`` at waypoints. With ``robot=False`` it stands
    still in the middle of the room facing +x.

    ``fps`` is the ground-truth rate (50 Hz: finer than every detector, which interpolate it).
    """
    spots, kinds = _check_office_args(n_people, duration_s, fps)
    rng = _rng(seed)
    n = int(round(duration_s * fps)) + 1
    t = np.arange(n) / fps
    plan, walks, sits = _plan_people(n_people, duration_s, rng, spots, kinds)
    pos, vel, posture = _follow_plans(plan, t)
    robot_pose = _robot_patrol(t, rng) if robot else np.tile([OFFICE_SIZE[0] / 2, OFFICE_SIZE[1] / 2, 0.0], (n, 1))
    return OfficeScene(t=t, positions=pos, velocities=vel, posture=posture, present=posture >= 0,
                       robot_pose=robot_pose, clutter=_CLUTTER.copy(), fps=float(fps), pois=_office_pois(), walks=walks,
                       sits=sits, meta=_office_meta(seed, robot))


def _check_office_args(n_people, duration_s, fps) -> tuple[np.ndarray, list[str]]:
    """Refuse bad arguments; the exclusive points of interest ``(S, 2)`` (desk seats, kitchen spots, printer)
    and their kinds."""
    if isinstance(n_people, bool) or not isinstance(n_people, (int, np.integer)) or n_people < 1:
        raise ValueError(f"n_people must be an integer >= 1, got {n_people!r}")
    _check_positive("duration_s", float(duration_s))
    _check_positive("fps", float(fps))
    spots = np.concatenate([_DESK_SEATS, _KITCHEN, _PRINTER])  # exclusive points of interest
    kinds = ["desk"] * len(_DESK_SEATS) + ["kitchen"] * len(_KITCHEN) + ["printer"] * len(_PRINTER)
    if n_people > len(spots):
        raise ValueError(f"n_people must be at most {len(spots)} (points of interest), got {n_people}")
    return spots, kinds


def _plan_people(n_people: int, duration_s: float, rng: np.random.Generator, spots: np.ndarray,
                 kinds: list[str]) -> tuple[list[list[tuple]], list[dict], list[dict]]:
    """Every person's plan, the walks and the seated spells, event-driven: each person alternates dwell -> walk ->
    dwell, the one free first moves next, and a destination is reserved on departure.

    A plan entry: ``("dwell", t0, t1, xy, posture)`` | ``("walk", t0, t1, a, b, v_cruise, ramp, step_len, sway,
    phase)`` | ``("away", t0, t1)``.
    """
    start = rng.choice(len(spots), n_people, replace=False)
    reserved = {int(s) for s in start}
    plan: list[list[tuple]] = [[] for _ in range(n_people)]
    walks: list[dict] = []
    sits: list[dict] = []
    cur_xy = [spots[s].copy() for s in start]
    cur_spot: list[int | None] = [int(s) for s in start]
    t_free = np.zeros(n_people)
    for p in range(n_people):
        t_free[p] = _initial_dwell(p, kinds[start[p]], cur_xy[p], rng, plan[p], sits)
    while True:
        p = int(np.argmin(t_free))
        t0 = float(t_free[p])
        if t0 >= duration_s:
            break
        if cur_spot[p] is not None:
            reserved.discard(cur_spot[p])
        dst_spot, b, kind = _choose_destination(cur_xy[p], spots, kinds, reserved, rng)
        t1 = _plan_walk(p, t0, cur_xy[p], b, kind, rng, plan[p], walks)
        cur_xy[p], cur_spot[p] = b.copy(), dst_spot
        t_free[p], reentry = _plan_arrival(p, t1, b, kind, duration_s, rng, plan[p], sits)
        if reentry is not None:
            cur_xy[p] = reentry
    return plan, walks, sits


def _initial_dwell(p: int, kind: str, xy: np.ndarray, rng: np.random.Generator, plan: list, sits: list) -> float:
    """Person ``p``'s first dwell at its start spot from t = 0 (seated at a desk, or standing); its end time."""
    if kind == "desk" and rng.random() < P_SIT_AT_DESK:
        d, post = rng.uniform(0.2, 1.0) * rng.uniform(*SIT_S), SITTING
    else:
        d, post = rng.uniform(0.2, 1.0) * rng.uniform(*STAND_S), STANDING
    plan.append(("dwell", 0.0, d, xy.copy(), post))
    if post == SITTING:
        sits.append({"person": p, "t0": 0.0, "t1": d})
    return d


def _choose_destination(a: np.ndarray, spots: np.ndarray, kinds: list[str], reserved: set,
                        rng: np.random.Generator) -> tuple[int | None, np.ndarray, str]:
    """``(spot or None, xy, kind)``: a free exclusive spot (then reserved) or a door (never reserved), at least
    ``MIN_WALK_M`` from ``a``."""
    free = [s for s in range(len(spots)) if s not in reserved and np.linalg.norm(spots[s] - a) >= MIN_WALK_M]
    far_doors = [d for d in range(len(_DOORS)) if np.linalg.norm(_DOORS[d] - a) >= MIN_WALK_M]
    c = int(rng.integers(len(free) + len(far_doors)))
    if c < len(free):
        reserved.add(free[c])
        return free[c], spots[free[c]], kinds[free[c]]
    return None, _DOORS[far_doors[c - len(free)]], "door"


def _plan_walk(p: int, t0: float, a: np.ndarray, b: np.ndarray, kind: str, rng: np.random.Generator, plan: list,
               walks: list) -> float:
    """Append person ``p``'s straight walk from ``a`` to ``b`` starting at ``t0`` (speed, ramps, gait sway drawn
    here) to its plan and to ``walks``; its end time."""
    length = float(np.linalg.norm(b - a))
    v_mean = rng.uniform(*WALK_MEAN_SPEED)
    dur = length / v_mean
    ramp = min(WALK_RAMP_S, 0.25 * dur)  # cruise speed at most 1.33 x the walk's mean
    v_cruise = length / (dur - ramp)
    step_len = rng.uniform(*STEP_LENGTH_M)
    sway = rng.uniform(*SWAY_AMPLITUDE_M)
    phase = rng.uniform(0, 2 * np.pi)
    plan.append(("walk", t0, t0 + dur, a.copy(), b.copy(), v_cruise, ramp, step_len, sway, phase))
    walks.append({"person": p, "t0": t0, "t1": t0 + dur, "length": length, "mean_speed": length / dur,
                  "to": kind, "from_xy": a.copy(), "to_xy": b.copy()})
    return t0 + dur


def _plan_arrival(p: int, t1: float, b: np.ndarray, kind: str, duration_s: float, rng: np.random.Generator,
                  plan: list, sits: list) -> tuple[float, np.ndarray | None]:
    """Append what person ``p`` does on reaching ``b`` (a ``kind``) at ``t1``: sit at a desk, leave through a door,
    or stand; ``(free again at, the door it re-enters by, or None)``."""
    if kind == "desk" and rng.random() < P_SIT_AT_DESK:
        d = rng.uniform(*SIT_S)
        plan.append(("dwell", t1, t1 + d, b.copy(), SITTING))
        if t1 < duration_s:
            sits.append({"person": p, "t0": t1, "t1": min(t1 + d, duration_s)})
        return t1 + d, None
    if kind == "door" and rng.random() < P_LEAVE_AT_DOOR:
        d = rng.uniform(*AWAY_S)
        plan.append(("away", t1, t1 + d))
        return t1 + d, _DOORS[int(rng.integers(len(_DOORS)))].copy()  # re-enter at a random door
    d = rng.uniform(*STAND_S)
    plan.append(("dwell", t1, t1 + d, b.copy(), STANDING))
    return t1 + d, None


def _follow_plans(plan: list[list[tuple]], t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Positions ``(P, T, 2)``, velocities ``(P, T, 2)`` (NaN where absent) and postures ``(P, T)`` (-1 where
    absent) of the people following their plans at the frame times ``t``."""
    n_people, n = len(plan), len(t)
    pos = np.full((n_people, n, 2), np.nan)
    vel = np.full((n_people, n, 2), np.nan)
    posture = np.full((n_people, n), -1, dtype=np.int8)
    for p in range(n_people):
        for entry in plan[p]:
            kind, t0, t1 = entry[0], entry[1], entry[2]
            m = (t >= t0) & (t < t1) if t1 < t[-1] else (t >= t0)
            if not m.any():
                continue
            if kind == "dwell":
                pos[p, m] = entry[3]
                vel[p, m] = 0.0
                posture[p, m] = entry[4]
            elif kind == "away":
                posture[p, m] = -1  # positions stay NaN
            else:
                pos[p, m], vel[p, m] = _walk_motion(entry, t[m])
                posture[p, m] = WALKING
    return pos, vel, posture


def _walk_motion(entry: tuple, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Position and velocity ``(len(t), 2)`` along a plan's ``"walk"`` entry: the smooth-walk arc length along the
    straight line plus the lateral gait sway."""
    t0 = entry[1]
    a, b, v_cruise, ramp, step_len, sway, phase = entry[3:]
    length = float(np.linalg.norm(b - a))
    u = (b - a) / length
    nrm = np.array([-u[1], u[0]])
    s, speed, accel = _smooth_walk(t, t0, length, v_cruise, ramp)
    # gait sway: phase advances with distance walked; one lateral cycle per stride (2 steps);
    # its amplitude follows the speed (no sway at rest)
    ph = phase + 2 * np.pi * s / (2 * step_len)
    lat = sway * np.sin(ph) * (speed / v_cruise)
    dlat = sway * (np.cos(ph) * np.pi * speed / step_len * speed + np.sin(ph) * accel) / v_cruise
    return a + s[:, None] * u + lat[:, None] * nrm, speed[:, None] * u + dlat[:, None] * nrm


def _office_pois() -> dict:
    """The points of interest by kind, and the robot's waypoints."""
    return {"desk": _DESK_SEATS.copy(), "kitchen": _KITCHEN.copy(), "door": _DOORS.copy(), "printer": _PRINTER.copy(),
            "robot_waypoints": _ROBOT_LOOP.copy()}


def _office_meta(seed, robot: bool) -> dict:
    """The generator's parameters (``OfficeScene.meta``)."""
    return {
        "seed": seed if not isinstance(seed, np.random.Generator) else "generator",
        "office_size_m": OFFICE_SIZE,
        "walk_mean_speed_mps": WALK_MEAN_SPEED,
        "walk_ramp_s": WALK_RAMP_S,
        "step_length_m": STEP_LENGTH_M,
        "sway_amplitude_m": SWAY_AMPLITUDE_M,
        "sit_s": SIT_S,
        "stand_s": STAND_S,
        "away_s": AWAY_S,
        "p_sit_at_desk": P_SIT_AT_DESK,
        "p_leave_at_door": P_LEAVE_AT_DOOR,
        "robot_speed_mps": ROBOT_SPEED if robot else (0.0, 0.0),
        "robot_turn_rate_rps": ROBOT_TURN_RATE,
    }


def _robot_patrol(t: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Robot pose ``(T, 3)``: turn in place to the next waypoint, drive straight, pause; loop (assumption)."""
    wp = _ROBOT_LOOP
    i = int(rng.integers(len(wp)))
    xy = wp[i].copy()
    nxt = wp[(i + 1) % len(wp)]
    yaw = float(np.arctan2(*(nxt - xy)[::-1]))
    segs = []  # (t0, t1, kind, data)
    tc = 0.0
    T = float(t[-1])
    while tc <= T:
        j = (i + 1) % len(wp)
        b = wp[j]
        d = b - xy
        target = float(np.arctan2(d[1], d[0]))
        dyaw = float(np.angle(np.exp(1j * (target - yaw))))
        tt = abs(dyaw) / ROBOT_TURN_RATE
        segs.append((tc, tc + tt, "turn", (xy.copy(), yaw, dyaw)))
        tc += tt
        yaw = target
        length = float(np.linalg.norm(d))
        v = rng.uniform(*ROBOT_SPEED)
        ramp = min(1.0, 0.4 * length / v)
        dur = length / v + ramp
        segs.append((tc, tc + dur, "drive", (xy.copy(), b.copy(), length, length / (dur - ramp), ramp)))
        tc += dur
        xy = b.copy()
        pause = rng.uniform(*ROBOT_PAUSE_S)
        segs.append((tc, tc + pause, "pause", (xy.copy(), yaw)))
        tc += pause
        i = j
    out = np.empty((len(t), 3))
    for t0, t1, kind, data in segs:
        m = (t >= t0) & (t < t1)
        if not m.any():
            continue
        if kind == "turn":
            a, y0, dy = data
            s = (t[m] - t0) / max(t1 - t0, 1e-9)
            out[m, :2] = a
            out[m, 2] = y0 + dy * s
        elif kind == "drive":
            a, b, length, v_cruise, ramp = data
            s = _smooth_walk(t[m], t0, length, v_cruise, ramp)[0]
            u = (b - a) / length
            out[m, :2] = a + s[:, None] * u
            out[m, 2] = np.arctan2(u[1], u[0])
        else:
            out[m, :2] = data[0]
            out[m, 2] = data[1]
    out[:, 2] = np.angle(np.exp(1j * out[:, 2]))  # wrap to (-pi, pi]
    return out


# ---------------------------------------------------------------------------------------------------------
# Pass-by encounters (seed 003 §III)
# ---------------------------------------------------------------------------------------------------------

PASSBY_SIDES = ("left", "right")
PASSBY_TIMINGS = ("early", "mid", "late")
PASSBY_KINDS = ("human_human", "robot_human")
# Lead of the circumvention onset before closest approach (s). The seed states only that the three
# conditions are 500 ms apart (§III-A); the absolute values are an assumption.
ONSET_LEAD_S = {"early": 2.5, "mid": 2.0, "late": 1.5}


@dataclass
class PassBy:
    """One head-on pass-by in a corridor along x (world frame, metres, seconds).

    ``t``: ``(T,)``; ``k``: ``(T, 2)`` the human (heading +x); ``l``: ``(T, 2)`` the other agent (heading -x;
    a human for ``human_human``, the robot for ``robot_human``); ``robot_pose``: ``(T, 3)`` x, y, yaw of the
    robot (``None`` for ``human_human``); ``labels``: side, timing, kind and the class name
    ``"<side>_<timing>"``; ``t_closest``: time at which the agents are level (x_k = x_l), where their
    distance is smallest after both have stepped aside; ``onset_k``/``onset_l``: circumvention onsets
    (``onset_l`` is ``None`` when l does not circumvent); ``params``: the trial's random draws.
    """

    t: np.ndarray
    k: np.ndarray
    l: np.ndarray  # noqa: E741 -- the seed's name for the second agent
    robot_pose: np.ndarray | None
    labels: dict
    t_closest: float
    onset_k: float
    onset_l: float | None
    fps: float
    params: dict = field(default_factory=dict)

    @property
    def min_distance(self) -> float:
        return float(np.linalg.norm(self.k - self.l, axis=-1).min())


def _lateral(t: np.ndarray, onset: float, offset: float, move_s: float, back_at: float, back_s: float) -> np.ndarray:
    """Minimum-jerk step aside by ``offset`` m over ``move_s`` s from ``onset``, and back from ``back_at``."""
    out = offset * minimum_jerk((t - onset) / move_s)
    return out - offset * minimum_jerk((t - back_at) / back_s)


def make_passby(
    side: str,
    timing: str,
    seed: int | np.random.Generator | None = 0,
    kind: str = "human_human",
    fps: float | None = None,
    jitter_m: float | None = None,
    after_s: float = 3.0,
) -> PassBy:
    """A pass-by encounter in a corridor (seed 003 §III): k walks +x, l comes head-on along -x.

    ``side``: ``'left'``/``'right'``, the side to which the circumventing agent(s) step relative to their own
    heading (QTC ``c``/``d`` = ``-``/``+``); ``timing``: ``'early'``/``'mid'``/``'late'``, the onset of the
    lateral move ``ONSET_LEAD_S`` = 2.5/2.0/1.5 s before closest approach (500 ms apart as in §III-A; the
    absolute leads are an assumption) plus a per-trial jitter uniform in +-0.1 s that is the same draw for
    every timing of one seed (so one seed's three timings are exactly 500 ms apart).

    ``kind='human_human'`` (the seed's motion-capture training data, §III): both walk at 1.0-1.4 m/s, both
    step aside by 0.5-0.9 m (each its own draw), each onset with its own jitter; positions carry 1 cm
    Gaussian jitter (motion-capture-like; default ``fps`` 50 Hz, an assumption: the seed does not give the
    capture rate). ``kind='robot_human'`` (the seed's trial): the robot l drives straight at a constant
    0.4-0.6 m/s, only the human steps aside; ground truth is clean (``jitter_m`` 0: the detectors add the
    sensing noise). Per trial: start distance 8-11 m, initial lateral offsets N(0, 0.05) m, a smooth
    +-5 % speed fluctuation of each human, the step aside lasting 60-90 % of the lead and the return to the
    original line starting 0.3-0.8 s after closest approach and lasting 1.2-1.8 s. The trial ends
    ``after_s`` after closest approach.
    """
    if side not in PASSBY_SIDES:
        raise ValueError(f"side must be one of {PASSBY_SIDES}, got {side!r}")
    if timing not in PASSBY_TIMINGS:
        raise ValueError(f"timing must be one of {PASSBY_TIMINGS}, got {timing!r}")
    if kind not in PASSBY_KINDS:
        raise ValueError(f"kind must be one of {PASSBY_KINDS}, got {kind!r}")
    fps = 50.0 if fps is None else float(fps)
    _check_positive("fps", fps)
    _check_positive("after_s", float(after_s))
    jitter_m = (0.01 if kind == "human_human" else 0.0) if jitter_m is None else float(jitter_m)
    if not np.isfinite(jitter_m) or jitter_m < 0:
        raise ValueError(f"jitter_m must be >= 0, got {jitter_m!r}")
    rng = _rng(seed)
    # all draws in a fixed order, independent of side and timing
    d0 = rng.uniform(8.0, 11.0)
    v_k = rng.uniform(1.0, 1.4)
    v_l = rng.uniform(1.0, 1.4) if kind == "human_human" else rng.uniform(0.4, 0.6)
    y0_k, y0_l = rng.normal(0.0, 0.05, 2)
    off_k, off_l = rng.uniform(0.5, 0.9, 2)
    jit_k, jit_l = rng.uniform(-0.1, 0.1, 2)
    frac_k, frac_l = rng.uniform(0.6, 0.9, 2)
    back_k, back_l = rng.uniform(0.3, 0.8, 2)
    back_dur_k, back_dur_l = rng.uniform(1.2, 1.8, 2)
    fl_amp = rng.uniform(0.0, 0.05, 2)
    fl_hz = rng.uniform(0.2, 0.5, 2)
    fl_ph = rng.uniform(0.0, 2 * np.pi, 2)
    noise_seed = int(rng.integers(2**31))

    t_ca_nom = d0 / (v_k + v_l)
    T = t_ca_nom + after_s + 1.0
    t = np.arange(int(np.ceil(T * fps)) + 1) / fps

    def _x(v: float, i: int, human: bool) -> np.ndarray:  # distance travelled with a smooth speed fluctuation
        if not human:
            return v * t
        w = 2 * np.pi * fl_hz[i]
        return v * t + v * fl_amp[i] / w * (np.sin(w * t + fl_ph[i]) - np.sin(fl_ph[i]))

    x_k = -d0 / 2 + _x(v_k, 0, True)
    x_l = d0 / 2 - _x(v_l, 1, kind == "human_human")
    gap = x_l - x_k
    i = int(np.flatnonzero(gap <= 0)[0])
    t_ca = float(t[i - 1] + gap[i - 1] / (gap[i - 1] - gap[i]) * (t[i] - t[i - 1]))  # linear interpolation
    t_end = t_ca + after_s
    keep = t <= t_end + 1e-9
    t, x_k, x_l = t[keep], x_k[keep], x_l[keep]

    sign = 1.0 if side == "left" else -1.0  # k heads +x: its left is +y; l heads -x: its left is -y
    lead = ONSET_LEAD_S[timing]
    onset_k = t_ca - lead + jit_k
    y_k = y0_k + sign * _lateral(t, onset_k, off_k, frac_k * lead, t_ca + back_k, back_dur_k)
    if kind == "human_human":
        onset_l: float | None = t_ca - lead + jit_l
        y_l = y0_l - sign * _lateral(t, onset_l, off_l, frac_l * lead, t_ca + back_l, back_dur_l)
    else:
        onset_l = None
        y_l = np.full_like(t, y0_l)
    k = np.stack([x_k, y_k], -1)
    l = np.stack([x_l, y_l], -1)  # noqa: E741
    if jitter_m > 0:
        nrng = np.random.default_rng(noise_seed)
        k = k + nrng.normal(0.0, jitter_m, k.shape)
        l = l + nrng.normal(0.0, jitter_m, l.shape)  # noqa: E741
    robot_pose = None
    if kind == "robot_human":
        robot_pose = np.column_stack([l, np.full(len(t), np.pi)])
    labels = {"side": side, "timing": timing, "kind": kind, "class": f"{side}_{timing}"}
    params = {"start_distance_m": d0, "speed_k_mps": v_k, "speed_l_mps": v_l, "offset_k_m": off_k,
              "offset_l_m": off_l if kind == "human_human" else 0.0, "lead_s": lead, "jitter_m": jitter_m,
              "onset_jitter_k_s": jit_k, "onset_jitter_l_s": jit_l if kind == "human_human" else 0.0}
    return PassBy(t=t, k=k, l=l, robot_pose=robot_pose, labels=labels, t_closest=t_ca, onset_k=float(onset_k),
                  onset_l=None if onset_l is None else float(onset_l), fps=fps, params=params)


def make_passby_set(n_per_condition: int, kind: str = "human_human", seed: int = 0) -> list[PassBy]:
    """``n_per_condition`` trials for each of the six (side, timing) conditions, one seed stream.

    The seed trained each of its six HMMs on 162-189 human-human chains (§III-A) and ran 7 robot trials per
    side (§III).
    """
    if isinstance(n_per_condition, bool) or not isinstance(n_per_condition, (int, np.integer)) or n_per_condition < 1:
        raise ValueError(f"n_per_condition must be an integer >= 1, got {n_per_condition!r}")
    rng = np.random.default_rng(seed)
    return [make_passby(s, tm, rng, kind=kind) for s in PASSBY_SIDES for tm in PASSBY_TIMINGS
            for _ in range(n_per_condition)]
