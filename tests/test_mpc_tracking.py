"""Issue 17 item 1: the joint MPC's tracking options (terminal cost / constraint of Eq. 19, move blocking, trajectory
and ramp references, the ssn inner solver) and the offline tracking bound, against closed forms and against the
same QPs written here independently (stage by stage from Eq. 18) and solved by OSQP."""

import dataclasses
import math
import warnings

import numpy as np
import pytest

from hriml.quiet import fd1_silenced
from hriml.robot.mpc import PRESETS, JointMPC, MPCConfig, block_matrix, preset, rollout
from hriml.robot.tracking_bound import best_tracking

TRACK = preset("tracking")
VMAX, AMAX = TRACK.qdot_max, TRACK.qddot_max


# ------------------------------------------------------------------------------------------ independent reference
def stage_maps(cfg):
    """``(Aq, Av, owner)``: q_k = q_0 + k ts qdot_0 + Aq[k] m and qdot_k = qdot_0 + Av[k] m for k = 0..N, m the
    moves; ``owner[k]`` the move that stage k applies. From Eq. 18 term by term:
    q_k = q_0 + k ts qdot_0 + ts^2 sum_{j<k} (k - j - 1/2) u_j, qdot_k = qdot_0 + ts sum_{j<k} u_j."""
    N, ts = cfg.horizon, cfg.ts
    owner = []
    for b, n in enumerate(cfg.blocks or (1,) * N):
        owner += [b] * n
    nm = max(owner) + 1
    Aq, Av = np.zeros((N + 1, nm)), np.zeros((N + 1, nm))
    for k in range(N + 1):
        for j in range(k):
            Aq[k, owner[j]] += ts * ts * (k - j - 0.5)
            Av[k, owner[j]] += ts
    return Aq, Av, owner


def weights(cfg):
    """Stage weights of (q_k - r_k)^2 and (qdot_k - rdot_k)^2, k = 0..N: Q, then Q_N (default Q) at N, plus
    the terminal cost's weight on q_N."""
    N = cfg.horizon
    wq, wv = np.full(N + 1, cfg.Q[0]), np.full(N + 1, cfg.Q[1])
    if cfg.Q_N is not None:
        wq[N], wv[N] = cfg.Q_N
    if cfg.terminal != "none":
        wq[N] += cfg.terminal_weight
    return wq, wv


def objective(cfg, q0, v0, r, rd, m):
    """Eq. 21 with the config's l_N, by stepping Eq. 18 stage by stage: one instance, moves m."""
    _, _, owner = stage_maps(cfg)
    wq, wv = weights(cfg)
    q, v, J = q0, v0, 0.0
    for k in range(cfg.horizon):
        u = m[owner[k]]
        J += wq[k] * (q - r[k]) ** 2 + wv[k] * (v - rd[k]) ** 2 + cfg.R * u * u
        q, v = q + v * cfg.ts + 0.5 * u * cfg.ts**2, v + u * cfg.ts
    return J + wq[-1] * (q - r[-1]) ** 2 + wv[-1] * (v - rd[-1]) ** 2


def osqp_reference(cfg, q0, v0, R, RD, hard=None):
    """OSQP (eps 1e-10, polished) on every instance: the QP in the moves, with |qdot_k| <= VMAX at every stage
    k = 1..N, |m| <= AMAX and, where ``hard[i]``, q_N = r_N."""
    import osqp
    import scipy.sparse as sp

    Aq, Av, owner = stage_maps(cfg)
    wq, wv = weights(cfg)
    nm, N = Aq.shape[1], cfg.horizon
    E = np.zeros((N, nm))
    E[np.arange(N), owner] = 1.0
    P = 2.0 * (Aq.T @ (wq[:, None] * Aq) + Av.T @ (wv[:, None] * Av) + cfg.R * E.T @ E)
    A = np.vstack([Av[1:], np.eye(nm), Aq[N:]])
    solver = osqp.OSQP()
    solver.setup(P=sp.csc_matrix(np.triu(P)), q=np.zeros(nm), A=sp.csc_matrix(A), l=-np.ones(A.shape[0]),
                 u=np.ones(A.shape[0]), eps_abs=1e-10, eps_rel=1e-10, polishing=True, verbose=False,
                 max_iter=1_000_000)
    out = np.zeros((len(q0), nm))
    with fd1_silenced():  # OSQP's C code prints polishing notes to fd 1
        for i in range(len(q0)):
            k = np.arange(N + 1) * cfg.ts
            eq = q0[i] + k * v0[i] - R[i]
            lin = 2.0 * Aq.T @ (wq * eq) + 2.0 * Av.T @ (wv * (v0[i] - RD[i]))
            t_free = R[i, -1] - q0[i] - N * cfg.ts * v0[i]
            on = hard is not None and hard[i]
            lo = np.r_[np.full(N, -VMAX - v0[i]), np.full(nm, -AMAX), t_free if on else -1e20]
            hi = np.r_[np.full(N, VMAX - v0[i]), np.full(nm, AMAX), t_free if on else 1e20]
            solver.update(q=lin, l=lo, u=hi)
            res = solver.solve(raise_error=False)
            assert res.info.status == "solved", (i, res.info.status)
            out[i] = res.x
    return out


def instances(cfg, M, seed, terminal_reachable=False):
    """Starts anywhere within the limits and smooth references over the horizon (an offset, a slope up to 2.5 rad/s,
    a sine), with their derivative: a mix that saturates the box and the velocity bound often."""
    rng = np.random.default_rng(seed)
    t = np.arange(cfg.horizon + 1) * cfg.ts
    q0, v0 = rng.uniform(-math.pi, math.pi, M), rng.uniform(-VMAX, VMAX, M)
    a, b = rng.uniform(-1.0, 1.0, M), rng.uniform(-2.5, 2.5, M)
    c, w, ph = rng.uniform(0.0, 1.0, M), rng.uniform(1.0, 4.0, M), rng.uniform(0.0, 2 * math.pi, M)
    R = q0[:, None] + a[:, None] + b[:, None] * t + c[:, None] * np.sin(w[:, None] * t + ph[:, None])
    RD = b[:, None] + (c * w)[:, None] * np.cos(w[:, None] * t + ph[:, None])
    if terminal_reachable:  # r_N near the free response's q_N: reachable within the horizon
        R[:, -1] = q0 + cfg.horizon * cfg.ts * v0 + rng.uniform(-0.3, 0.3, M)
    return q0, v0, R, RD


def stage_velocities(cfg, v0, m):
    _, Av, _ = stage_maps(cfg)
    return v0[:, None] + m @ Av[1:].T


def check_against_osqp(cfg, q0, v0, R, RD, sol, U, gap_tol=1e-7):
    J_mpc = np.array([objective(cfg, q0[i], v0[i], R[i], RD[i], sol.u[i]) for i in range(len(q0))])
    J_ref = np.array([objective(cfg, q0[i], v0[i], R[i], RD[i], U[i]) for i in range(len(q0))])
    gap = (J_mpc - J_ref) / np.maximum(1.0, np.abs(J_ref))
    assert gap.max() < gap_tol, gap.max()
    assert gap.min() > -1e-5  # below the optimum only by what the 1e-6 constraint tolerance allows
    assert np.abs(sol.u).max() <= AMAX  # the box holds exactly
    # the velocity bound at EVERY stage (the solver's rows are the block ends only: equivalent, linear in k)
    assert np.abs(stage_velocities(cfg, v0, sol.u)).max() <= VMAX + 1e-6
    return gap


# ------------------------------------------------------------------------------------------ presets and config
def test_seed_preset_is_the_default_and_the_presets_are_named():
    assert preset("seed") == MPCConfig() == MPCConfig.from_name("seed")
    seed = MPCConfig()
    assert (seed.horizon, seed.ts, seed.Q, seed.R, seed.terminal, seed.blocks, seed.reference, seed.inner,
            seed.direction) == (4, 0.16, (10.0, 4.0), 2.0, "none", None, "hold", "panoc", "lbfgs")
    assert set(PRESETS) == {"seed", "tracking", "tracking_hard"}
    assert preset("tracking_hard") == dataclasses.replace(TRACK, terminal="hard")
    assert JointMPC("tracking").config == TRACK and TRACK.preset_name == "tracking"


@pytest.mark.parametrize("make", [lambda: preset("nope"), lambda: JointMPC("nope")])
def test_an_unknown_preset_names_the_known_ones(make):
    with pytest.raises(ValueError, match=r"unknown preset 'nope'; expected one of \['seed', 'tracking', "
                                         r"'tracking_hard'\]"):
        make()


@pytest.mark.parametrize("kw, field", [
    ({"terminal": "firm"}, "terminal"), ({"terminal_weight": -1.0}, "terminal_weight"),
    ({"terminal_weight": float("nan")}, "terminal_weight"), ({"Q_N": (1.0,)}, "Q_N"),
    ({"Q_N": (1.0, -2.0)}, r"Q_N\[1\]"),
    ({"blocks": (1, 2)}, "blocks"), ({"blocks": (0, 4)}, "blocks"), ({"blocks": (2, 2.0)}, "blocks"),
    ({"blocks": ()}, "blocks"), ({"reference": "linear"}, "reference"), ({"inner": "qp"}, "inner"),
])
def test_bad_config_values_are_refused_naming_the_field(kw, field):
    with pytest.raises(ValueError, match=rf"MPCConfig: {field}"):
        MPCConfig(**kw)


def test_block_matrix_closed_form():
    assert np.array_equal(block_matrix(5, (2, 3)), [[1, 0], [1, 0], [0, 1], [0, 1], [0, 1]])
    assert np.array_equal(block_matrix(3, None), np.eye(3))
    assert np.array_equal(block_matrix(4, (1, 1, 1, 1)), np.eye(4))
    E = block_matrix(TRACK.horizon, TRACK.blocks)
    assert E.shape == (TRACK.horizon, len(TRACK.blocks)) and (E.sum(axis=1) == 1).all()
    assert list(E.sum(axis=0)) == list(TRACK.blocks)
    assert TRACK.n_moves == len(TRACK.blocks) and MPCConfig().n_moves == 4


# ------------------------------------------------------------------------------------------ optimality vs OSQP
def test_tracking_preset_with_a_trajectory_reference_matches_osqp():
    q0, v0, R, RD = instances(TRACK, 150, seed=1)
    sol = JointMPC(TRACK, n_joints=1).solve_batch(q0, v0, R, RD)
    assert sol.converged and sol.u.shape == (150, TRACK.n_moves)
    U = osqp_reference(TRACK, q0, v0, R, RD)
    check_against_osqp(TRACK, q0, v0, R, RD, sol, U)
    assert np.abs(sol.u - U).max() < 1e-4
    v = stage_velocities(TRACK, v0, U)
    assert (np.abs(v).max(axis=1) > VMAX - 1e-6).mean() > 0.2 and (np.abs(U).max(axis=1) > AMAX - 1e-6).mean() > 0.3


def test_ramp_point_reference_is_the_extrapolated_trajectory():
    q0, v0, R, RD = instances(TRACK, 60, seed=2)
    qr, vr = R[:, 0], RD[:, 0]
    mpc = JointMPC(TRACK, n_joints=1)
    point = mpc.solve_batch(q0, v0, qr, vr)
    t = np.arange(TRACK.horizon + 1) * TRACK.ts
    Rr, RDr = qr[:, None] + vr[:, None] * t, np.repeat(vr[:, None], t.size, axis=1)
    U = osqp_reference(TRACK, q0, v0, Rr, RDr)
    check_against_osqp(TRACK, q0, v0, Rr, RDr, point, U)
    # and the same problem given as a trajectory, qdot_ref held
    traj = mpc.solve_batch(q0, v0, Rr, vr)
    assert np.abs(traj.u - point.u).max() < 1e-6


@pytest.mark.parametrize("terminal", ["soft", "hard"])
def test_seed_horizon_with_the_terminal_of_eq19_matches_osqp(terminal):
    cfg = dataclasses.replace(MPCConfig(), terminal=terminal, terminal_weight=100.0, inner="ssn", penalty0=1e6)
    q0, v0, R, RD = instances(cfg, 120, seed=3, terminal_reachable=terminal == "hard")
    R[:, :-1] = R[:, :1]  # a goal held, as in the seed's Eq. 19, except q_N for the hard rows
    RD[:] = 0.0
    mpc = JointMPC(cfg, n_joints=1)
    sol = mpc.solve_batch(q0, v0, R, RD)
    assert sol.converged
    hard = None
    if terminal == "hard":
        lo, hi = mpc.terminal_reach(v0)
        need = R[:, -1] - q0 - cfg.horizon * cfg.ts * v0
        hard = (need > lo + 1e-6) & (need < hi - 1e-6)
        assert np.array_equal(~hard, sol.terminal_infeasible) and hard.mean() > 0.3 and (~hard).any()
        qN = rollout(q0, v0, sol.u @ block_matrix(cfg.horizon, cfg.blocks).T, cfg.ts)[0][:, -1]
        assert np.abs(qN - R[:, -1])[hard].max() < 1e-6
    U = osqp_reference(cfg, q0, v0, R, RD, hard=hard)
    check_against_osqp(cfg, q0, v0, R, RD, sol, U)


def test_ssn_inner_solver_on_the_seed_problem_matches_osqp():
    cfg = dataclasses.replace(MPCConfig(), inner="ssn")
    rng = np.random.default_rng(4)
    M = 300
    q0, v0 = rng.uniform(-math.pi, math.pi, M), rng.uniform(-VMAX, VMAX, M)
    qr = q0 + rng.uniform(-6.0, 6.0, M)
    vr = np.where(rng.random(M) < 0.2, rng.uniform(-VMAX, VMAX, M), 0.0)
    sol = JointMPC(cfg, n_joints=1).solve_batch(q0, v0, qr, vr)
    R, RD = np.repeat(qr[:, None], cfg.horizon + 1, 1), np.repeat(vr[:, None], cfg.horizon + 1, 1)
    U = osqp_reference(cfg, q0, v0, R, RD)
    check_against_osqp(cfg, q0, v0, R, RD, sol, U)
    # and PANOC (the seed's solver) reaches the same optimum
    panoc = JointMPC(MPCConfig(), n_joints=1).solve_batch(q0, v0, qr, vr)
    assert np.abs(panoc.u - sol.u).max() < 1e-4


def test_terminal_reach_is_the_lp_optimum():
    """The closed-form reachable interval of q_N against scipy's LP over the moves with the velocity bound at every
    stage (also checks that bounding the block ends only loses nothing)."""
    from scipy.optimize import linprog

    Aq, Av, _ = stage_maps(TRACK)
    rng = np.random.default_rng(5)
    v0 = np.r_[rng.uniform(-VMAX, VMAX, 20), VMAX, -VMAX, 0.0]
    lo, hi = JointMPC(TRACK, n_joints=1).terminal_reach(v0)
    nm = Aq.shape[1]
    for i, v in enumerate(v0):
        A_ub = np.vstack([Av[1:], -Av[1:]])
        b_ub = np.r_[np.full(TRACK.horizon, VMAX - v), np.full(TRACK.horizon, VMAX + v)]
        bounds = [(-AMAX, AMAX)] * nm
        top = -linprog(-Aq[-1], A_ub=A_ub, b_ub=b_ub, bounds=bounds, method="highs").fun
        bottom = linprog(Aq[-1], A_ub=A_ub, b_ub=b_ub, bounds=bounds, method="highs").fun
        assert abs(hi[i] - top) < 1e-7 and abs(lo[i] - bottom) < 1e-7, (v, hi[i], top, lo[i], bottom)


# ------------------------------------------------------------------------------------------ hard terminal fallback
def test_hard_terminal_out_of_reach_warns_once_flags_and_equals_the_soft_preset():
    N, ts = TRACK.horizon, TRACK.ts
    t = np.arange(N + 1) * ts
    q, v = np.array([0.2, 0.2]), np.array([0.0, 0.5])
    R = np.vstack([0.2 + 0.5 * t / t[-1], 0.2 + 10.0 * t / t[-1]])  # joint 1: 10 rad within the horizon, out of reach
    RD = np.vstack([np.full(N + 1, 0.5 / t[-1]), np.full(N + 1, 10.0 / t[-1])])
    hard = JointMPC("tracking_hard", n_joints=2)
    with pytest.warns(RuntimeWarning, match=r"preset 'tracking_hard'.*terminal constraint of Eq. 19.*joints \[1\]"):
        hard.step(q, v, R, RD)
    sol = hard.last_solution
    assert sol.converged and list(sol.terminal_infeasible) == [False, True]
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # once per controller: the next step is silent, and still flags it
        hard.step(q, v, R, RD)
    assert list(hard.last_solution.terminal_infeasible) == [False, True]
    soft = JointMPC("tracking", n_joints=2).solve(q, v, R, RD)
    assert np.abs(sol.u[1] - soft.u[1]).max() < 1e-6  # the documented fallback: the soft preset's solution
    qN = rollout(q, v, sol.u @ block_matrix(N, TRACK.blocks).T, ts)[0][:, -1]
    assert abs(qN[0] - R[0, -1]) < 1e-6 and abs(qN[1] - R[1, -1]) > 5.0
    hard.reset()  # re-arms the warning
    with pytest.warns(RuntimeWarning, match="terminal constraint"):
        hard.step(q, v, R, RD)


def test_reference_shapes_are_checked():
    mpc = JointMPC("tracking", n_joints=2)
    N = TRACK.horizon
    with pytest.raises(ValueError, match=rf"q_ref must have shape \(2,\) or \(2, {N + 1}\)"):
        mpc.solve(np.zeros(2), np.zeros(2), np.zeros((2, N)))
    with pytest.raises(ValueError, match=r"qdot_ref must have shape \(2,\) or \(2,\) like q_ref"):
        mpc.solve(np.zeros(2), np.zeros(2), np.zeros(2), np.zeros((2, N + 1)))
    with pytest.raises(ValueError, match=r"q_ref\[1, 3\] is not finite"):
        bad = np.zeros((2, N + 1))
        bad[1, 3] = np.nan
        mpc.solve(np.zeros(2), np.zeros(2), bad)
    a = mpc.solve(np.zeros(2), np.zeros(2), np.ones((2, N + 1)))  # qdot_ref defaults to 0
    b = mpc.solve(np.zeros(2), np.zeros(2), np.ones((2, N + 1)), np.zeros(2))
    assert np.abs(a.u - b.u).max() < 1e-9


# ------------------------------------------------------------------------------------------ the offline bound
def test_bound_of_a_feasible_reference_is_zero():
    dt, T = 0.02, 400
    u = 1.5 * np.sin(1.3 * dt * np.arange(T))  # |u| <= 1.5, |qdot| <= 1.5 / 1.3 < 1.5: inside both limits
    q, v = np.empty(T + 1), np.empty(T + 1)
    q[0], v[0] = 0.3, -1.5 / 1.3
    for k in range(T):
        q[k + 1], v[k + 1] = q[k] + dt * v[k] + 0.5 * dt * dt * u[k], v[k] + dt * u[k]
    ref = np.stack([q, q[::-1] - 0.3], axis=1)  # the time-reversed copy is a feasible trajectory too
    b = best_tracking(ref, ref[0], [v[0], -v[-1]], dt=dt, start=1)
    assert b.rms < 1e-6 and np.abs(b.q - ref).max() < 1e-5 and b.max_violation < 1e-6


@pytest.fixture(scope="module")
def step_case():
    dt, T, s = 0.02, 300, 100
    ref = np.zeros((T + 1, 2))
    ref[s:, 0], ref[s:, 1] = 1.0, -2.5  # steps at t = 2 s
    return dt, T, s, ref, best_tracking(ref, np.zeros(2), np.zeros(2), dt=dt, start=1)


def test_bound_of_a_step_respects_the_limits_and_anticipates(step_case):
    dt, T, s, ref, b = step_case
    assert b.max_violation < 1e-3 * AMAX
    assert np.abs(b.qdot).max() <= VMAX * (1 + 1e-4) and np.abs(b.u).max() <= AMAX * (1 + 1e-4)
    assert b.q[s - 5, 0] > 0.05 and b.q[s - 5, 1] < -0.1  # knowing the future it leaves before the step
    assert abs(b.q[-1, 0] - 1.0) < 1e-5 and abs(b.q[-1, 1] + 2.5) < 1e-5
    # time reversal with q -> 1 - q maps feasible trajectories of Eq. 18 onto feasible ones and the step onto
    # itself, so (far from both ends) the best error is point-symmetric about the step
    e = b.q[1:, 0] - ref[1:, 0]
    j = np.arange(40)
    assert np.abs(e[s - 1 + j] + e[s - 2 - j]).max() < 1e-4 and e[s - 1] < -0.4


@pytest.mark.parametrize("name, preview", [("seed", False), ("tracking", False), ("tracking", True),
                                           ("tracking_hard", True)])
def test_no_mpc_beats_the_bound_on_a_step(step_case, name, preview):
    dt, T, s, ref, b = step_case
    cfg = preset(name)
    stride = int(round(cfg.ts / dt))
    pad = np.vstack([ref, np.repeat(ref[-1:], cfg.horizon * stride + 1, axis=0)])
    mpc = JointMPC(cfg, n_joints=2)
    q, v = np.zeros(2), np.zeros(2)
    qs = [q]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # the hard terminal's note before the step
        for i in range(T):
            qr = pad[i + stride * np.arange(cfg.horizon + 1)].T if preview else ref[i]
            a = mpc.step(q, v, qr)
            q, v = q + v * dt + 0.5 * dt * dt * a, v + a * dt
            assert np.abs(v).max() <= VMAX + 1e-6 and np.abs(a).max() <= AMAX
            qs.append(q)
    rms = float(np.sqrt(np.mean((np.array(qs)[1:] - ref[1:]) ** 2)))
    assert rms >= b.rms * (1 - 1e-6), (rms, b.rms)


def test_bound_refuses_bad_input():
    with pytest.raises(ValueError, match="reference must be a finite"):
        best_tracking(np.array([[0.0], [np.nan]]), [0.0], [0.0])
    with pytest.raises(ValueError, match="qdot0 must be within qdot_max"):
        best_tracking(np.zeros((5, 1)), [0.0], [2.0])
    with pytest.raises(ValueError, match="start must be an integer"):
        best_tracking(np.zeros((5, 1)), [0.0], [0.0], start=9)


# ------------------------------------------------------------------------------------------ closed loop
def test_tracking_preset_closed_loop_follows_the_moving_reference_within_the_limits():
    from hriml.bench.mpc_tracking import errors, moving_reference, track

    n, skip = 250, 50
    r, rd, q0 = moving_reference(0, n, extra=TRACK.horizon)
    bound = best_tracking(r[:n + 1], q0, np.zeros(6), start=skip + 1)
    tr = track(TRACK, r, rd, q0, n, preview=True)
    seed = track(preset("seed"), r, rd, q0, n, preview=False)
    assert tr["fallback"] == 0 and tr["max_abs_qdot"] <= VMAX + 1e-6 and tr["max_abs_u"] <= AMAX
    e_tr, e_seed = errors(tr["q"], r, skip), errors(seed["q"], r, skip)
    assert e_tr["rms_joint_rad"] >= bound.rms * (1 - 1e-6)
    assert e_tr["rms_joint_rad"] < 0.1 * e_seed["rms_joint_rad"]
