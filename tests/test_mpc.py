"""The joint MPC (PANOC + ALM, hriml.robot.mpc) against an independent QP solved by OSQP, in closed loop, and
at its boundaries (iteration limits, bad input, infeasible starts)."""

import math
import warnings

import numpy as np
import pytest

from hriml.quiet import fd1_silenced
from hriml.robot.mpc import (
    JointMPC,
    MPCConfig,
    SolverNotConverged,
    horizon_matrices,
    rollout,
    safe_stop,
    simulate,
)

CFG = MPCConfig()
N, TS, VMAX, AMAX = CFG.horizon, CFG.ts, CFG.qdot_max, CFG.qddot_max
QP, QV, R = CFG.Q[0], CFG.Q[1], CFG.R
N_INSTANCES = 1500


# ------------------------------------------------------------------------------------------ independent reference
def objective(q0, v0, qr, vr, U):
    """Eq. 21 by stepping Eq. 18 stage by stage (x_0's stage included, Q_N = Q), for rows of instances."""
    q, v = q0.copy(), v0.copy()
    J = np.zeros_like(q)
    for k in range(N):
        J += QP * (q - qr) ** 2 + QV * (v - vr) ** 2 + R * U[:, k] ** 2
        q, v = q + v * TS + 0.5 * U[:, k] * TS**2, v + U[:, k] * TS
    return J + QP * (q - qr) ** 2 + QV * (v - vr) ** 2


def predicted_qdot(v0, U):
    """qdot_1..qdot_N of Eq. 18, stage by stage."""
    return v0[:, None] + TS * np.cumsum(U, axis=1)


def qp_matrices():
    """The MPC as a QP in u (states eliminated), written from Eq. 18 term by term: q_k = q_0 + k ts qdot_0 +
    ts^2 sum_{j<k} (k - j - 1/2) u_j, qdot_k = qdot_0 + ts sum_{j<k} u_j, k = 1..N."""
    Aq = np.zeros((N, N))
    Av = np.zeros((N, N))
    for k in range(1, N + 1):
        for j in range(k):
            Aq[k - 1, j] = TS**2 * (k - j - 0.5)
            Av[k - 1, j] = TS
    P = 2.0 * (QP * Aq.T @ Aq + QV * Av.T @ Av + R * np.eye(N))
    return Aq, Av, P


def solve_reference(q0, v0, qr, vr):
    """OSQP (eps 1e-9, polished) on every instance: min 1/2 u'Pu + c'u s.t. |qdot_{1..N}| <= VMAX, |u| <= AMAX."""
    import osqp  # the [test] extra installs it
    import scipy.sparse as sp

    Aq, Av, P = qp_matrices()
    solver = osqp.OSQP()
    solver.setup(P=sp.csc_matrix(np.triu(P)), q=np.zeros(N), A=sp.csc_matrix(np.vstack([Av, np.eye(N)])),
                 l=-np.ones(2 * N), u=np.ones(2 * N), eps_abs=1e-9, eps_rel=1e-9, polishing=True, verbose=False,
                 max_iter=1_000_000)
    U = np.zeros((len(q0), N))
    polish = []
    for i in range(len(q0)):
        eq = q0[i] + np.arange(1, N + 1) * TS * v0[i] - qr[i]
        lin = 2.0 * QP * Aq.T @ eq + 2.0 * QV * Av.T @ np.full(N, v0[i] - vr[i])
        lo = np.r_[np.full(N, -VMAX - v0[i]), np.full(N, -AMAX)]
        hi = np.r_[np.full(N, VMAX - v0[i]), np.full(N, AMAX)]
        solver.update(q=lin, l=lo, u=hi)
        res = solver.solve(raise_error=False)
        assert res.info.status == "solved", (i, res.info.status)
        polish.append(res.info.status_polish)
        U[i] = res.x
    return U, np.array(polish)


def random_instances(M, seed=0):
    """A fixed mix: small errors near the target, large errors (saturating u and often qdot), and starts at
    |qdot| close to the limit; q_ref anywhere, qdot_ref nonzero for a fifth."""
    rng = np.random.default_rng(seed)
    kind = rng.integers(0, 3, M)
    q0 = rng.uniform(-math.pi, math.pi, M)
    v0 = np.where(kind == 2, rng.choice([-1.0, 1.0], M) * rng.uniform(1.2, VMAX, M), rng.uniform(-VMAX, VMAX, M))
    qr = q0 + np.where(kind == 0, rng.uniform(-0.3, 0.3, M), rng.uniform(-6.0, 6.0, M))
    vr = np.where(rng.random(M) < 0.2, rng.uniform(-VMAX, VMAX, M), 0.0)
    return q0, v0, qr, vr


@pytest.fixture(scope="module")
def reference():
    data = random_instances(N_INSTANCES)
    with fd1_silenced():  # OSQP's C code prints polishing notes to fd 1 even when not verbose
        U, polish = solve_reference(*data)
    return data, U, polish


# ------------------------------------------------------------------------------------------ optimality
@pytest.mark.parametrize("direction", ["lbfgs", "newton"])
def test_matches_osqp_on_random_instances(reference, direction):
    (q0, v0, qr, vr), U_ref, polish = reference
    # polishing succeeded (1) or found no active constraint (2: the unconstrained optimum, exact to 1e-9)
    assert set(np.unique(polish)) <= {1, 2}
    v_ref = predicted_qdot(v0, U_ref)
    active_v = np.abs(v_ref).max(1) > VMAX - 1e-7
    active_u = np.abs(U_ref).max(1) > AMAX - 1e-7
    assert active_v.mean() > 0.05 and active_u.mean() > 0.1  # the set exercises both kinds of constraint

    mpc = JointMPC(MPCConfig(direction=direction))
    sol = mpc.solve_batch(q0, v0, qr, vr)
    assert sol.converged and sol.u.shape == (N_INSTANCES, N)
    J = objective(q0, v0, qr, vr, sol.u)
    J_ref = objective(q0, v0, qr, vr, U_ref)
    assert J_ref.min() > 1e-4
    gap = (J - J_ref) / J_ref
    assert np.abs(gap).max() < 1e-4, f"max relative objective gap {np.abs(gap).max():.3g}"
    viol_v = (np.abs(predicted_qdot(v0, sol.u)) - VMAX).max()
    assert viol_v <= 1e-6 and np.abs(sol.u).max() <= AMAX + 1e-12
    assert sol.max_violation <= 1e-6
    np.testing.assert_allclose(sol.cost, J, rtol=1e-9, atol=1e-9)  # the reported cost is Eq. 21
    assert np.abs(sol.u - U_ref).max() < 1e-3
    print(f"\n[{direction}] {N_INSTANCES} instances ({active_v.mean():.0%} with an active qdot bound, "
          f"{active_u.mean():.0%} with an active u bound): max |relative objective gap| {np.abs(gap).max():.2e}, "
          f"max qdot violation {max(viol_v, 0.0):.2e}, max |u - u_osqp| {np.abs(sol.u - U_ref).max():.2e}; "
          f"{sol.outer_iters} ALM / {sol.inner_iters} PANOC iterations (batched), {sol.seconds:.3f} s")


def test_batch_rows_are_independent_problems(reference):
    (q0, v0, qr, vr), U_ref, _ = reference
    mpc = JointMPC()
    one = mpc.solve(q0[:6], v0[:6], qr[:6], vr[:6])
    assert one.u.shape == (6, N) and one.u0.shape == (6,)
    np.testing.assert_allclose(one.u, U_ref[:6], atol=1e-4)
    np.testing.assert_array_equal(one.u0, one.u[:, 0])


def test_warm_start_gives_the_same_solution():
    mpc = JointMPC()
    q, v, r = np.zeros(6), np.array([0.0, 1.4, -1.4, 0.5, 0.0, 1.5]), np.array([1.0, 4.0, -4.0, -2.0, 0.1, 5.0])
    cold = mpc.solve(q, v, r)
    warm = mpc.solve(q + 0.01, v, r, warm_start=cold)
    again = mpc.solve(q + 0.01, v, r)
    assert cold.converged and warm.converged and again.converged
    np.testing.assert_allclose(warm.u, again.u, atol=1e-5)
    assert warm.inner_iters <= again.inner_iters
    warm_u = mpc.solve(q + 0.01, v, r, warm_start=cold.u)
    np.testing.assert_allclose(warm_u.u, again.u, atol=1e-5)


# ------------------------------------------------------------------------------------------ model and closed loop
def test_rollout_is_eq18_and_matches_the_horizon_matrices():
    rng = np.random.default_rng(1)
    q0, v0, U = rng.normal(size=5), rng.normal(size=5), rng.normal(size=(5, N))
    qs, vs = rollout(q0, v0, U, TS)
    assert qs.shape == vs.shape == (5, N + 1)
    q, v = q0.copy(), v0.copy()
    for k in range(N):
        np.testing.assert_allclose(qs[:, k], q, atol=1e-12)
        np.testing.assert_allclose(vs[:, k], v, atol=1e-12)
        q, v = q + v * TS + 0.5 * U[:, k] * TS**2, v + U[:, k] * TS
    np.testing.assert_allclose(qs[:, N], q, atol=1e-12)
    A, B = horizon_matrices(N, TS)
    Aq, Av, _ = qp_matrices()
    np.testing.assert_allclose(A, Aq, atol=1e-15)
    np.testing.assert_allclose(B, Av, atol=1e-15)
    # Eq. 18 is exact for the double integrator: holding u_0 for ts equals 8 periods of 20 ms
    q, v = q0.copy(), v0.copy()
    for _ in range(8):
        q, v = q + v * 0.02 + 0.5 * U[:, 0] * 0.02**2, v + U[:, 0] * 0.02
    np.testing.assert_allclose(qs[:, 1], q, atol=1e-12)
    np.testing.assert_allclose(vs[:, 1], v, atol=1e-12)


def reach_time(d, vmax=VMAX, amax=AMAX):
    """Minimum time to cover d from rest (terminal velocity free): a strict lower bound on entering a band."""
    d = np.abs(d)
    return np.where(d <= vmax**2 / (2 * amax), np.sqrt(2 * d / amax), d / vmax + vmax / (2 * amax))


def bangbang(d, vmax=VMAX, amax=AMAX):
    """Minimum rest-to-rest time (bang-bang, with cruise when the distance allows)."""
    d = np.abs(d)
    return np.where(d >= vmax**2 / amax, d / vmax + vmax / amax, 2 * np.sqrt(d / amax))


@pytest.mark.parametrize("direction", ["lbfgs", "newton"])
def test_closed_loop_step_respects_limits_and_converges(direction):
    q0 = np.array([0.0, -1.57, 1.57, -1.57, -1.57, 0.0])
    d = np.array([0.2, -0.5, 1.0, 2.0, -3.0, 5.0])  # the last one saturates qdot and u
    mpc = JointMPC(MPCConfig(direction=direction))
    cl = simulate(mpc, q0, np.zeros(6), q0 + d, duration=25.0)
    assert cl.q.shape == (1251, 6) and cl.u.shape == (1250, 6) and not cl.fallback.any()
    assert np.abs(cl.qdot).max() <= VMAX + 1e-6
    assert np.abs(cl.u).max() <= AMAX + 1e-12
    assert np.abs(cl.qdot[:, 5]).max() > VMAX - 1e-3  # the limit was reached, and held
    err = np.abs(cl.q - (q0 + d))
    assert err[-1].max() < 1e-3 and np.abs(cl.qdot[-1]).max() < 1e-3
    settle = np.array([(np.flatnonzero(err[:, j] > 1e-3).max() + 1) * 0.02 for j in range(6)])
    # no controller within the limits can be faster than the bound; the MPC is slower than bang-bang by
    # the factor its weights give (the seed's Q, R penalise speed), printed for the record
    assert (settle >= reach_time(d - 1e-3)).all()
    assert settle.max() < 25.0
    print(f"\n[{direction}] settle (1e-3 rad) {np.round(settle, 2).tolist()} s; bang-bang "
          f"{np.round(bangbang(d), 2).tolist()} s; ratio {np.round(settle / bangbang(d), 1).tolist()}; "
          f"median solve {1e3 * np.median(cl.seconds):.3f} ms")


# ------------------------------------------------------------------------------------------ failure handling
def test_iteration_limit_raises_with_the_solution():
    mpc = JointMPC(MPCConfig(max_outer=1, max_inner=1, direction="lbfgs"))
    q, v, r = np.zeros(6), np.full(6, 1.4), np.full(6, 5.0)
    with pytest.raises(SolverNotConverged) as exc:
        mpc.step(q, v, r)
    sol = exc.value.solution
    assert isinstance(exc.value, RuntimeError) and not sol.converged and sol.u.shape == (6, N)
    assert "not converged" in str(exc.value)
    # simulate: raise by default, or fall back to safe_stop and record it
    with pytest.raises(SolverNotConverged):
        simulate(mpc, q, v, r, duration=0.1)
    cl = simulate(mpc, q, v, r, duration=0.1, on_failure="safe_stop")
    assert cl.fallback.all()
    np.testing.assert_allclose(cl.u[0], -AMAX)  # braking
    assert (np.diff(np.abs(cl.qdot[:, 0])) < 0).all()


def test_safe_stop_brakes_at_max_deceleration_without_reversing():
    u = safe_stop([1.0, -0.03, 0.0, 0.06], 3.0, 0.02)
    np.testing.assert_allclose(u, [-3.0, 1.5, 0.0, -3.0])
    with pytest.raises(ValueError, match="qdot"):
        safe_stop([np.nan], 3.0, 0.02)
    with pytest.raises(ValueError, match="dt"):
        safe_stop([1.0], 3.0, 0.0)


def test_infeasible_start_brakes_at_full_deceleration():
    mpc = JointMPC()
    q, r = np.zeros(6), np.full(6, 10.0)
    v = np.array([2.5, -2.5, 1.9, 1.5, 0.0, -1.6])  # 1.9 and -1.6 can be braked within one stage (0.48 rad/s)
    sol = mpc.solve(q, v, r)
    assert sol.converged
    np.testing.assert_array_equal(sol.relaxed, [True, True, False, False, False, False])
    np.testing.assert_allclose(sol.u0[:2], [-AMAX, AMAX])
    vpred = predicted_qdot(v, sol.u)
    assert np.abs(vpred[2:]).max() <= VMAX + 1e-6  # the brakeable ones are back within the limit at stage 1
    # the relaxed bound is what braking reaches: max(VMAX, |v0| - k ts AMAX)
    bound = np.maximum(VMAX, 2.5 - TS * AMAX * np.arange(1, N + 1))
    assert (np.abs(vpred[:2]) <= bound + 1e-6).all()
    with pytest.warns(RuntimeWarning, match="beyond qdot_max"):
        u0 = mpc.step(q, v, r)
    np.testing.assert_allclose(u0, sol.u0, atol=1e-6)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        JointMPC().step(q, np.full(6, 1.9), r)  # brakeable: no warning


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"q": np.array([0.0, 0.0, np.nan, 0.0, 0.0, 0.0])}, r"q\[2\] is not finite"),
        ({"qdot": np.array([0.0, np.inf, 0.0, 0.0, 0.0, 0.0])}, r"qdot\[1\] is not finite"),
        ({"q_ref": np.zeros(5)}, r"q_ref must have shape \(6,\)"),
        ({"q": np.zeros((6, 1))}, r"q must have shape \(6,\)"),
        ({"qdot_ref": np.full(6, np.nan)}, r"qdot_ref\[0\] is not finite"),
        ({"q": ["a"] * 6}, r"q must be a numeric array"),
    ],
)
def test_bad_inputs_name_the_argument(kwargs, match):
    args = {"q": np.zeros(6), "qdot": np.zeros(6), "q_ref": np.ones(6), "qdot_ref": None} | kwargs
    mpc = JointMPC()
    with pytest.raises(ValueError, match=match):
        mpc.solve(**args)
    with pytest.raises(ValueError, match=match):
        mpc.step(**args)


def test_bad_config_and_warm_start():
    with pytest.raises(ValueError, match="horizon"):
        MPCConfig(horizon=0)
    with pytest.raises(ValueError, match="qdot_max"):
        MPCConfig(qdot_max=-1.0)
    with pytest.raises(ValueError, match="direction"):
        MPCConfig(direction="bfgs")
    with pytest.raises(ValueError, match="decrease"):
        MPCConfig(decrease=1.5)
    with pytest.raises(ValueError, match="n_joints"):
        JointMPC(n_joints=0)
    with pytest.raises(ValueError, match="warm_start"):
        JointMPC().solve(np.zeros(6), np.zeros(6), np.ones(6), warm_start=np.zeros((6, 3)))


# ------------------------------------------------------------------------------------------ benchmark plumbing
def test_bench_writes_tables(tmp_path):
    from hriml.bench.mpc import bangbang_time, bench_mpc, write_mpc_bench

    np.testing.assert_allclose(bangbang_time([0.3, 2.0]), bangbang([0.3, 2.0]))
    import osqp  # noqa: F401  (the [test] extra installs it)
    df = bench_mpc(n_steps=40, segment_s=0.4, solvers=("lbfgs", "newton", "osqp"))
    assert len(df) == 9 and set(df["solver"]) == {"lbfgs", "newton", "osqp"}
    assert set(df["scenario"]) == {"steps", "large", "moving"}
    assert (df["median_ms"] > 0).all() and (df["median_ms"] <= df["p99_ms"]).all()
    assert (df["max_violation"] <= 1e-6).all() and (df["max_abs_qdot"] <= VMAX + 1e-6).all()
    paths = write_mpc_bench(df, tmp_path / "mpc")
    md = paths["md"].read_text()
    assert "median_ms" in md and "Regenerate: `python -c" in md
    assert paths["csv"].exists() and paths["segments"].exists() and paths["environment"].exists()
