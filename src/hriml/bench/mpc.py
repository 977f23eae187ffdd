"""Benchmark of the joint MPC (:mod:`hriml.robot.mpc`): solve time per 50 Hz control step and tracking error.

The trajectory: the UR5 starts at rest at a typical working pose (:data:`HOME`) and is sent to a new random
joint target every ``segment_s`` seconds (``HOME`` plus a uniform offset of at most ``span`` rad per joint,
seeded). Each control period the MPC is solved from the measured state, warm-started from the previous
period as in the closed loop, and its first action is applied for 20 ms to the exact double integrator.

Per solver, side by side in one run on the same targets:
- the wall time of every :meth:`JointMPC.step` (input checks, solve, convergence check): median, p90, p99,
  max, with the mean ALM (outer) and PANOC (inner) iterations per step;
- the largest constraint violation of any solve, and the largest |qdot|, |u| actually applied;
- per target: the settle time (from then on every joint within ``settle_tol`` rad), the bang-bang lower bound
  (the minimum time of the slowest joint under the same limits), and the joint and Cartesian (tool flange, via
  :func:`hriml.robot.ur5.fk`, mm) error at the end of the segment — "at convergence".
``"osqp"``, when the package is installed, solves the same QP (6 joints stacked, warm-started, eps 1e-6,
polished) through its Python interface: a reference for what a compiled QP solver costs here.

Regenerate: ``hriml-bench mpc`` (writes ``experiments/mpc/``).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import os
import platform
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd

from hriml.files import atomic_write_text
from hriml.machine import cpu_model
from hriml.quiet import fd1_silenced
from hriml.robot.mpc import JointMPC, MPCConfig, horizon_matrices
from hriml.robot.ur5 import fk

__all__ = ["HOME", "bench_mpc", "bangbang_time", "write_mpc_bench", "main"]

#: A typical UR5 working pose (rad): upper arm level, forearm pointing forward-down, tool down.
HOME = np.array([0.0, -math.pi / 2, math.pi / 2, -math.pi / 2, -math.pi / 2, 0.0])

COMMAND = 'python -c "from hriml.bench.mpc import main; main()"'


def bangbang_time(distance, qdot_max: float = 1.5, qddot_max: float = 3.0) -> np.ndarray:
    """Minimum time (s) to move ``distance`` rad rest-to-rest under ``|qdot| <= qdot_max``,
    ``|qddot| <= qddot_max`` (bang-bang, with a cruise phase when the distance allows one)."""
    d = np.abs(np.asarray(distance, dtype=np.float64))
    d_full = qdot_max**2 / qddot_max  # distance covered accelerating to qdot_max and braking again
    return np.where(d >= d_full, d / qdot_max + qdot_max / qddot_max, 2.0 * np.sqrt(d / qddot_max))


class _OSQPController:
    """The same MPC as a QP (decisions u, states eliminated) for OSQP: 6 joints stacked block-diagonally."""

    def __init__(self, cfg: MPCConfig, n_joints: int):
        import osqp  # optional (the [test] extra): the reference solver only
        import scipy.sparse as sp  # the QP's matrices, for OSQP only

        N = cfg.horizon
        A, B = horizon_matrices(N, cfg.ts)
        H = 2.0 * (cfg.Q[0] * A.T @ A + cfg.Q[1] * B.T @ B + cfg.R * np.eye(N))
        eye_j = sp.identity(n_joints, format="csc")
        self.cfg, self.J, self.N, self.A, self.B = cfg, n_joints, N, A, B
        P = sp.kron(eye_j, sp.csc_matrix(np.triu(H)), format="csc")
        Acon = sp.kron(eye_j, sp.csc_matrix(np.vstack([B, np.eye(N)])), format="csc")
        self.solver = osqp.OSQP()
        self.solver.setup(P=P, q=np.zeros(n_joints * N), A=Acon, l=-np.ones(2 * n_joints * N),
                          u=np.ones(2 * n_joints * N), eps_abs=1e-6, eps_rel=1e-6, polishing=True, verbose=False,
                          warm_starting=True)
        self._kts = cfg.ts * np.arange(1, N + 1)
        self._abox = np.full((n_joints, N), cfg.qddot_max)

    def step(self, q, qdot, q_ref, qdot_ref=None):
        cfg, N = self.cfg, self.N
        eq = (q - q_ref)[:, None] + qdot[:, None] * self._kts
        ev = qdot if qdot_ref is None else qdot - qdot_ref
        lin = 2.0 * cfg.Q[0] * eq @ self.A + 2.0 * cfg.Q[1] * ev[:, None] * self.B.sum(0)
        vl = np.repeat((cfg.qdot_max - qdot)[:, None], N, 1)
        vu = np.repeat((-cfg.qdot_max - qdot)[:, None], N, 1)
        lo = np.concatenate([vu, -self._abox], 1).ravel()
        hi = np.concatenate([vl, self._abox], 1).ravel()
        self.solver.update(q=lin.ravel(), l=lo, u=hi)
        res = self.solver.solve(raise_error=False)
        if res.info.status != "solved":
            raise RuntimeError(f"osqp: {res.info.status}")
        u = res.x.reshape(self.J, N)
        v = qdot[:, None] + u @ self.B.T
        viol = max(float(np.abs(v).max()) - cfg.qdot_max, float(np.abs(u).max()) - cfg.qddot_max, 0.0)
        return u[:, 0].copy(), viol, 1, int(res.info.iter)


def _scenario(name: str, n_steps: int, dt: float, seg_steps: int, rng: np.random.Generator):
    """``(reference(i) -> (q_ref, qdot_ref or None), segment length in steps or None, start q)``."""
    J = HOME.size
    if name in ("steps", "large"):
        span = math.pi if name == "steps" else 2.0 * math.pi
        n_seg = -(-n_steps // seg_steps)
        lo, hi = -2.0 * math.pi, 2.0 * math.pi  # the UR5 joint limits
        targets = np.clip(HOME + rng.uniform(-span, span, size=(n_seg, J)), lo, hi)
        return (lambda i: (targets[min(i // seg_steps, n_seg - 1)], None)), seg_steps, HOME.copy()
    if name == "moving":
        # a wrist-like reference: two sines per joint (0.8 rad at ~1 rad/s, 0.3 rad at ~2.7 rad/s), random phases;
        # reference speeds up to ~1.9 rad/s, above the 1.5 rad/s limit at times; qdot_ref is its derivative
        ph = rng.uniform(0.0, 2.0 * math.pi, size=(2, J))
        w1, w2 = rng.uniform(0.8, 1.2, J), rng.uniform(2.2, 3.2, J)

        def ref(i):
            t = i * dt
            q = HOME + 0.8 * np.sin(w1 * t + ph[0]) + 0.3 * np.sin(w2 * t + ph[1])
            return q, 0.8 * w1 * np.cos(w1 * t + ph[0]) + 0.3 * w2 * np.cos(w2 * t + ph[1])

        return ref, None, ref(0)[0]
    raise ValueError(f"bench_mpc: unknown scenario {name!r} (expected 'steps', 'large' or 'moving')")


def _run(solver: str, scenario: str, reference, seg_steps, q0, n_steps: int, dt: float, cfg: MPCConfig,
         settle_tol: float, fk) -> tuple[dict, list[dict]]:
    J = HOME.size
    if solver == "osqp":
        ctrl = _OSQPController(cfg, J)
        step = ctrl.step
    else:
        mpc = JointMPC(dataclasses.replace(cfg, direction=solver), n_joints=J)

        def step(q, v, r, vr):
            a = mpc.step(q, v, r, vr)
            s = mpc.last_solution
            return a, s.max_violation, s.outer_iters, s.inner_iters

    q, v = q0.copy(), np.zeros(J)
    times = np.empty(n_steps)
    outer, inner = np.empty(n_steps), np.empty(n_steps)
    viol = vmax = umax = 0.0
    err = np.empty(n_steps + 1)
    cart = np.full(n_steps + 1, np.nan)
    segs = []
    seg_start_q = q.copy()
    for i in range(n_steps):
        r, vr = reference(i)
        if seg_steps and i % seg_steps == 0:
            seg_start_q = q.copy()
        t0 = time.perf_counter()
        a, vi, no, ni = step(q, v, r, vr)
        times[i] = time.perf_counter() - t0
        outer[i], inner[i] = no, ni
        viol = max(viol, vi)
        umax = max(umax, float(np.abs(a).max()))
        q = q + v * dt + 0.5 * dt * dt * a
        v = v + a * dt
        vmax = max(vmax, float(np.abs(v).max()))
        r_next = reference(i + 1)[0] if not seg_steps or (i + 1) % seg_steps else r
        err[i + 1] = float(np.abs(q - r_next).max())
        if fk is not None and not seg_steps:
            cart[i + 1] = 1000.0 * float(np.linalg.norm(fk(q)[:3, 3] - fk(r_next)[:3, 3]))
        if seg_steps and ((i + 1) % seg_steps == 0 or i + 1 == n_steps):
            s_idx = i // seg_steps
            e = err[s_idx * seg_steps + 1:i + 2]
            above = np.flatnonzero(e > settle_tol)
            full = (i + 1 - s_idx * seg_steps) == seg_steps
            settled = full and (above.size == 0 or above[-1] < e.size - 1)
            row = {"scenario": scenario, "solver": solver, "segment": s_idx, "full_segment": full,
                   "max_step_rad": float(np.abs(r - seg_start_q).max()),
                   "bangbang_s": float(bangbang_time(r - seg_start_q, cfg.qdot_max, cfg.qddot_max).max()),
                   "settle_s": (0 if above.size == 0 else above[-1] + 1) * dt if settled else float("nan"),
                   "err_joint_rad": float(np.abs(q - r).max())}
            row["settle_over_bangbang"] = row["settle_s"] / row["bangbang_s"] if row["bangbang_s"] > 0 else np.nan
            if fk is not None:
                row["err_cart_mm"] = 1000.0 * float(np.linalg.norm(fk(q)[:3, 3] - fk(r)[:3, 3]))
            segs.append(row)
    ms = times * 1000.0
    summary = {
        "scenario": scenario, "solver": solver, "steps": n_steps,
        "median_ms": float(np.median(ms)), "p90_ms": float(np.percentile(ms, 90)),
        "p99_ms": float(np.percentile(ms, 99)), "max_ms": float(ms.max()), "mean_ms": float(ms.mean()),
        "mean_outer": float(outer.mean()), "mean_inner": float(inner.mean()), "max_inner": int(inner.max()),
        "max_violation": viol, "max_abs_qdot": vmax, "max_abs_u": umax,
    }
    if seg_steps:
        full = pd.DataFrame(segs)
        full = full[full["full_segment"]]
        ok = np.isfinite(full["settle_s"])
        summary.update({
            "targets_settled": f"{int(ok.sum())}/{len(full)}",
            "settle_over_bangbang_median": float(full["settle_over_bangbang"][ok].median()) if ok.any()
            else float("nan"),
            "err_end_joint_rad_max": float(full["err_joint_rad"].max()) if len(full) else float("nan"),
        })
        if fk is not None:
            summary["err_end_cart_mm_max"] = float(full["err_cart_mm"].max()) if len(full) else float("nan")
    else:
        skip = min(n_steps // 2, int(round(2.0 / dt)))  # 2 s of start-up transient (half of a short run)
        summary["track_rms_joint_rad"] = float(np.sqrt(np.mean(err[skip + 1:] ** 2)))
        if fk is not None:
            summary["track_rms_cart_mm"] = float(np.sqrt(np.mean(cart[skip + 1:] ** 2)))
    return summary, segs


def bench_mpc(n_steps: int = 2000, seed: int = 0, scenarios: tuple[str, ...] = ("steps", "large", "moving"),
              solvers: tuple[str, ...] = ("lbfgs", "newton", "osqp"), segment_s: float = 15.0, dt: float = 0.02,
              settle_tol: float = 1e-3, config: MPCConfig | None = None) -> pd.DataFrame:
    """Run the closed loop of every scenario with every solver; one summary row per (scenario, solver).

    Scenarios (all seeded, all starting at rest): ``"steps"``: a random target ``HOME + U(-pi, pi)`` per joint
    every ``segment_s`` s; ``"large"``: the same with ``U(-2 pi, 2 pi)`` clipped to the joint limits (moves
    that saturate qdot_max); ``"moving"``: a wrist-like moving reference with its velocity as ``qdot_ref``.
    ``solvers``: ``"lbfgs"`` / ``"newton"`` (PANOC + ALM with that direction) and ``"osqp"`` (skipped when
    the package is missing). The per-target table is ``df.attrs["segments"]`` (a list of dicts), the machine
    ``df.attrs["environment"]``.
    """
    if not isinstance(n_steps, (int, np.integer)) or isinstance(n_steps, bool) or n_steps < 1:
        raise ValueError(f"bench_mpc: n_steps must be an integer >= 1, got {n_steps!r}")
    cfg = config if config is not None else MPCConfig()
    seg_steps = max(1, int(round(segment_s / dt)))
    env = {"command": COMMAND, "cpu": cpu_model(), "cores": os.cpu_count(), "python": platform.python_version(),
           "numpy": np.__version__, "platform": platform.platform(), "n_steps": int(n_steps), "seed": int(seed),
           "segment_s": segment_s, "dt": dt, "settle_tol_rad": settle_tol, "config": dataclasses.asdict(cfg)}
    refs = {}
    for k, name in enumerate(scenarios):
        refs[name] = _scenario(name, n_steps, dt, seg_steps, np.random.default_rng([seed, k]))
    rows, segs = [], []
    for name in scenarios:
        reference, seg, q0 = refs[name]
        for solver in solvers:
            if solver == "osqp":
                try:
                    import osqp  # optional (the [test] extra): skip its rows without it
                except ImportError:
                    continue
                env["osqp"] = osqp.__version__
                with fd1_silenced():  # OSQP's C code prints polishing notes to fd 1 even when not verbose
                    summary, sg = _run(solver, name, reference, seg, q0, n_steps, dt, cfg, settle_tol, fk)
            elif solver in ("lbfgs", "newton"):
                summary, sg = _run(solver, name, reference, seg, q0, n_steps, dt, cfg, settle_tol, fk)
            else:
                raise ValueError(f"bench_mpc: unknown solver {solver!r} (expected 'lbfgs', 'newton' or 'osqp')")
            rows.append(summary)
            segs.extend(sg)
    df = pd.DataFrame(rows)
    df.attrs["segments"] = segs
    df.attrs["environment"] = env
    return df


def write_mpc_bench(df: pd.DataFrame, out_dir="experiments/mpc") -> dict[str, Path]:
    """Write ``mpc_bench.csv`` (the summary), ``mpc_segments.csv`` (per target), ``mpc_bench.md`` and
    ``environment.json`` into ``out_dir``, each atomically (complete or absent)."""
    out = Path(out_dir)
    env = df.attrs.get("environment", {})
    segs = pd.DataFrame(df.attrs.get("segments", []))
    paths = {"csv": out / "mpc_bench.csv", "segments": out / "mpc_segments.csv", "md": out / "mpc_bench.md",
             "environment": out / "environment.json"}
    atomic_write_text(paths["csv"], df.to_csv(index=False))
    atomic_write_text(paths["segments"], segs.to_csv(index=False))

    def table(frame, cols):
        cols = [c for c in cols if c in frame.columns]
        return frame[cols].to_markdown(index=False, floatfmt=".4g")

    timing = ["scenario", "solver", "median_ms", "p90_ms", "p99_ms", "max_ms", "mean_outer", "mean_inner",
              "max_inner", "max_violation", "max_abs_qdot", "max_abs_u"]
    lines = [
        "# Joint MPC (PANOC + ALM): solve time per 50 Hz control step, tracking error",
        "",
        f"Machine: {env.get('cpu', '?')}, {env.get('cores', '?')} cores; Python {env.get('python', '?')}, "
        f"NumPy {env.get('numpy', '?')}" + (f", OSQP {env['osqp']}" if "osqp" in env else "") + ".",
        f"{env.get('n_steps', '?')} control steps per run (dt = {env.get('dt', '?')} s), seed {env.get('seed', '?')}, "
        "warm-started every step; time of `JointMPC.step` (checks + solve).",
        "",
        "## Solve time per control step (ms)",
        "",
        table(df, timing),
        "",
    ]
    steps = df[df["scenario"].isin(["steps", "large"])] if "scenario" in df else df.iloc[:0]
    if len(steps):
        lines += [
            "## Step targets: error at convergence",
            "",
            f"A new target every {env.get('segment_s', '?')} s. Settled: every joint within "
            f"{env.get('settle_tol_rad', '?')} rad from then on; `settle_over_bangbang`: the settle time over the "
            "minimum (bang-bang) time of the slowest joint; errors at the end of each full segment (Cartesian: "
            "tool flange, `hriml.robot.ur5.fk`).",
            "",
            table(steps, ["scenario", "solver", "targets_settled", "settle_over_bangbang_median",
                          "err_end_joint_rad_max", "err_end_cart_mm_max"]),
            "",
        ]
    moving = df[df["scenario"] == "moving"] if "scenario" in df else df.iloc[:0]
    if len(moving):
        lines += [
            "## Moving reference: tracking error (RMS after a 2 s start-up)",
            "",
            table(moving, ["scenario", "solver", "track_rms_joint_rad", "track_rms_cart_mm"]),
            "",
        ]
    if not segs.empty:
        lines += ["## Per target", "", segs.to_markdown(index=False, floatfmt=".4g"), ""]
    lines += [f"Regenerate: `{env.get('command', COMMAND)}`", ""]
    atomic_write_text(paths["md"], "\n".join(lines))
    atomic_write_text(paths["environment"], json.dumps(env, indent=2, default=str) + "\n")
    return paths


def main(argv: list[str] | None = None) -> int:
    """``hriml-bench mpc``: run :func:`bench_mpc`, write ``experiments/mpc/`` and print the summary."""
    ap = argparse.ArgumentParser(prog="hriml-bench mpc", description=__doc__.split("\n\n")[0])
    ap.add_argument("--steps", type=int, default=2000, help="control steps (50 Hz) per run")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--segment-s", type=float, default=15.0, help="seconds per random step target")
    ap.add_argument("--scenarios", nargs="+", default=["steps", "large", "moving"],
                    choices=["steps", "large", "moving"])
    ap.add_argument("--solvers", nargs="+", default=["lbfgs", "newton", "osqp"], choices=["lbfgs", "newton", "osqp"])
    ap.add_argument("--out", default="experiments/mpc", help="output folder")
    args = ap.parse_args(argv)
    if args.steps < 1:
        print(f"hriml-bench mpc: --steps must be >= 1, got {args.steps}", file=sys.stderr)
        return 2
    df = bench_mpc(n_steps=args.steps, seed=args.seed, scenarios=tuple(args.scenarios),
                   solvers=tuple(args.solvers), segment_s=args.segment_s)
    paths = write_mpc_bench(df, args.out)
    with pd.option_context("display.width", 250, "display.max_columns", 40):
        print(df.to_string(index=False))
    print(f"wrote {', '.join(str(p) for p in paths.values())}")
    return 0
