"""Tracking with the joint MPC (:mod:`hriml.robot.mpc`) against the best any controller could do (issue 17).

The reference is the benchmark's ``moving`` scenario (:mod:`hriml.bench.mpc`: a wrist-like two-sine reference
per joint, speeds up to ~1.9 rad/s and accelerations up to ~4 rad/s^2, above the 1.5 rad/s and 3 rad/s^2
limits at times), the loop the same 50 Hz one (measure, :meth:`JointMPC.step` warm-started, apply ``u0`` for
20 ms to the exact double integrator). Each configuration runs

- with **preview**: the reference over the horizon, ``q_ref`` (J, N + 1) at the stage times (what a forecaster
  of the wrist would give; here the true future, a perfect forecast), or
- **causal**: only the current ``q_ref``, ``qdot_ref``, held or extrapolated by the config's ``reference``.

The bound (:func:`hriml.robot.tracking_bound.best_tracking`, OSQP) is the best trajectory under the same limits
with the whole future known. Errors are counted after a 2 s start-up as in ``hriml-bench mpc``; "RMS joint" is
pooled over joints and samples (what the bound minimises), "RMS max-joint" is ``hriml-bench mpc``'s figure
(the worst joint per sample), "RMS tool" the tool-flange distance (``hriml.robot.ur5.fk``, mm).

No tuning on the test references: :func:`tune` picks the tracking preset's horizon, blocks and weights on the
tuning references (seeds 100-104, 20 s each); the table reports the held-out seeds 0-2 (seed 0 is
``hriml-bench mpc``'s ``moving`` scenario), 40 s each. :func:`timing` measures the solve time of the presets
side by side (lockstep on one reference, so a busy machine slows them alike).

Regenerate: ``hriml-bench mpc-tracking`` (writes ``experiments/mpc/tracking*.{csv,md}``, ``tuning.{csv,md}``
and ``tracking.png``; ~5 min on 2 busy cores; ``--no-tune`` keeps ``tuning.*`` and skips the grid).
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import platform
import sys
import time
import warnings
from pathlib import Path

import numpy as np
import pandas as pd

from hriml.bench.mpc import _scenario
from hriml.machine import cpu_model
from hriml.robot.mpc import JointMPC, MPCConfig, SolverNotConverged, preset, safe_stop
from hriml.robot.tracking_bound import best_tracking
from hriml.robot.ur5 import fk
from hriml.tables import new_figure, save_figure, write_table

__all__ = ["ROWS", "TUNING_SEEDS", "TEST_SEEDS", "STRUCTURES", "moving_reference", "track", "tune", "tracking_table",
           "timing", "main"]

DT = 0.02
SKIP_S = 2.0
TUNING_SEEDS = (100, 101, 102, 103, 104)
TEST_SEEDS = (0, 1, 2)
_MOVING_INDEX = 2  # the moving scenario's place in hriml-bench mpc's default list: its generator's stream


def _ablation() -> dict[str, MPCConfig]:
    """The table's rows: the seed, each change of the tracking preset alone on the seed, and the presets. The
    rows other than the seed use the tracking preset's solver (``inner``, ``penalty0``: the same optimum as
    PANOC, reached faster on these stiffer problems)."""
    seed, tr = preset("seed"), preset("tracking")
    solver = {"inner": tr.inner, "penalty0": tr.penalty0}
    return {
        "seed": seed,
        "seed + soft terminal": dataclasses.replace(seed, terminal="soft", terminal_weight=tr.terminal_weight,
                                                    **solver),
        "seed + hard terminal": dataclasses.replace(seed, terminal="hard", terminal_weight=tr.terminal_weight,
                                                    **solver),
        "seed + retuned Q, R": dataclasses.replace(seed, Q=tr.Q, R=tr.R, **solver),
        "seed + blocked horizon": dataclasses.replace(seed, horizon=tr.horizon, ts=tr.ts, blocks=tr.blocks,
                                                      **solver),
        "tracking": tr,
        "tracking_hard": preset("tracking_hard"),
    }


#: (row name, preview) pairs of the table: every row with preview, the seed and the tracking preset also causal
ROWS = [(name, True) for name in _ablation()] + [("seed", False), ("tracking", False)]


def moving_reference(seed: int, n_steps: int, extra: int = 0, dt: float = DT):
    """``(r, rdot, q0)``: the ``moving`` reference of ``hriml-bench mpc`` (same generator and stream) sampled
    at steps ``0..n_steps + extra`` (``(T, 6)`` arrays), and its start pose."""
    ref, _, q0 = _scenario("moving", n_steps, dt, 1, np.random.default_rng([seed, _MOVING_INDEX]))
    r, rd = zip(*(ref(i) for i in range(n_steps + extra + 1)), strict=True)
    return np.array(r), np.array(rd), q0


def track(cfg: MPCConfig, r, rd, q0, n_steps: int, preview: bool, dt: float = DT) -> dict:
    """The 50 Hz closed loop of ``cfg`` on the sampled reference; returns the trajectory ``q`` (n_steps + 1, J),
    per-step solve ``seconds``, the number of steps that fell back to :func:`safe_stop`, the terminal warnings
    and flagged steps, and the largest |qdot|, |u| applied and constraint violation of any solve."""
    stride = cfg.ts / dt
    if preview and abs(stride - round(stride)) > 1e-9:
        raise ValueError(f"track: preview needs ts a multiple of dt = {dt}, got ts = {cfg.ts}")
    stages = int(round(stride)) * np.arange(cfg.horizon + 1)
    if preview and n_steps + stages[-1] >= len(r):
        raise ValueError(f"track: the reference needs {n_steps + stages[-1] + 1} samples for preview, has {len(r)}")
    J = r.shape[1]
    mpc = JointMPC(cfg, n_joints=J)
    q, v = q0.copy(), np.zeros(J)
    qs, secs = np.empty((n_steps + 1, J)), np.empty(n_steps)
    qs[0] = q
    fallback = flagged = 0
    viol = vmax = umax = 0.0
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        for i in range(n_steps):
            qr, vr = (r[i + stages].T, rd[i + stages].T) if preview else (r[i], rd[i])
            t0 = time.perf_counter()
            try:
                a = mpc.step(q, v, qr, vr)
                sol = mpc.last_solution
            except SolverNotConverged as e:
                sol, a = e.solution, safe_stop(v, cfg.qddot_max, dt)
                fallback += 1
            secs[i] = time.perf_counter() - t0
            flagged += bool(sol.terminal_infeasible is not None and sol.terminal_infeasible.any())
            viol, umax = max(viol, sol.max_violation), max(umax, float(np.abs(a).max()))
            q, v = q + v * dt + 0.5 * dt * dt * a, v + a * dt
            vmax = max(vmax, float(np.abs(v).max()))
            qs[i + 1] = q
    terminal_warnings = sum("terminal constraint" in str(w.message) for w in caught)
    return {"q": qs, "seconds": secs, "fallback": fallback, "terminal_warnings": terminal_warnings,
            "terminal_flagged": flagged, "max_violation": viol, "max_abs_qdot": vmax, "max_abs_u": umax}


def errors(q, r, skip: int, bound=None) -> dict:
    """RMS of ``q - r`` over samples ``skip + 1..``: pooled (rad), of the worst joint (rad), at the tool (mm);
    with ``bound`` (the bound's trajectory), also the pooled RMS of ``q - bound`` (rad): how far the run is from
    the best trajectory itself."""
    e = q[skip + 1:] - r[skip + 1:len(q)]
    tool = np.array([np.linalg.norm(fk(a)[:3, 3] - fk(b)[:3, 3]) for a, b in zip(q[skip + 1:], r[skip + 1:len(q)],
                                                                                   strict=True)])
    out = {"rms_joint_rad": float(np.sqrt(np.mean(e**2)))}
    if bound is not None:
        out["rms_vs_bound_rad"] = float(np.sqrt(np.mean((q[skip + 1:] - bound[skip + 1:len(q)]) ** 2)))
    return {**out, "rms_max_joint_rad": float(np.sqrt(np.mean(np.abs(e).max(axis=1) ** 2))),
            "rms_tool_mm": 1000.0 * float(np.sqrt(np.mean(tool**2)))}


def _pooled_rms(q, r, skip):
    return float(np.sqrt(np.mean((q[skip + 1:] - r[skip + 1:len(q)]) ** 2)))


#: the tuning grid's horizons (stages of 20 ms, one per control period) and their move blocks
STRUCTURES = {
    "0.5 s, 7 moves": (25, (1, 1, 1, 2, 4, 8, 8)),
    "1.0 s, 10 moves": (50, (1, 1, 1, 2, 3, 4, 6, 8, 12, 12)),
    "1.2 s, 10 moves": (60, (1, 1, 1, 2, 3, 4, 6, 8, 12, 22)),
    "1.5 s, 11 moves": (75, (1, 1, 1, 2, 3, 4, 6, 8, 12, 16, 21)),
    "2.0 s, 12 moves": (100, (1, 1, 1, 2, 3, 4, 6, 8, 12, 16, 21, 25)),
}


#: where :func:`tune` starts: the tracking preset's fixed fields, the tuned ones at neutral values
TUNE_START = dataclasses.replace(preset("tracking"), Q=(1000.0, 1.0), R=1e-2, terminal="soft", terminal_weight=1e3)


def tune(n_steps: int = 1000, seeds=TUNING_SEEDS, log=print) -> pd.DataFrame:
    """Coordinate search for the tracking preset on the tuning references only (with preview), three stages:
    the horizon and its blocks (:data:`STRUCTURES`, at the preset's weights), then ``Q_vel`` and ``R`` at the
    best structure (``Q_pos`` stays 1000: scaling every weight together changes no solution), then the terminal
    weight (0: no terminal cost) at the best of those. The search starts from :data:`TUNE_START` (the preset's
    fixed fields — ``ts``, ``reference``, ``inner``, ``penalty0`` — with Q = (1000, 1), R = 0.01 and the soft
    terminal cost 1000), never from the values it chooses. The score is the target's: the mean over ``seeds`` of
    the pooled joint RMS over the bound's (:func:`best_tracking` on each tuning reference). One row per
    candidate with that score and the mean and worst pooled RMS, sorted best first (ties keep the search
    order)."""
    base = TUNE_START
    skip = int(round(SKIP_S / DT))
    extra = max(h for h, _ in STRUCTURES.values())
    refs = []
    for s in seeds:
        r, rd, q0 = moving_reference(s, n_steps, extra=extra)
        refs.append((r, rd, q0, best_tracking(r[:n_steps + 1], q0, np.zeros(q0.size), dt=DT, start=skip + 1).rms))

    rows, seen = [], {}

    def score(stage, cfg):
        if cfg in seen:  # scored at an earlier stage
            return seen[cfg]
        rms = [_pooled_rms(track(cfg, r, rd, q0, n_steps, True)["q"], r, skip) for r, rd, q0, _ in refs]
        name = next((k for k, (h, b) in STRUCTURES.items() if (h, b) == (cfg.horizon, cfg.blocks)), "?")
        rows.append({"stage": stage, "structure": name, "horizon": cfg.horizon, "blocks": str(cfg.blocks),
                     "Q_pos": cfg.Q[0], "Q_vel": cfg.Q[1], "R": cfg.R, "terminal": cfg.terminal,
                     "terminal_weight": cfg.terminal_weight if cfg.terminal != "none" else 0.0,
                     "mean_rms_joint_rad": float(np.mean(rms)), "worst_rms_joint_rad": float(np.max(rms)),
                     "mean_x_bound": float(np.mean([x / b for x, (*_, b) in zip(rms, refs, strict=True)]))})
        log(f"  tune {stage}: {name} Q={cfg.Q} R={cfg.R:g} terminal={cfg.terminal} "
            f"{cfg.terminal_weight:g}: mean RMS {rows[-1]['mean_rms_joint_rad']:.5f} rad, "
            f"x{rows[-1]['mean_x_bound']:.3f} the bound")
        seen[cfg] = rows[-1]["mean_x_bound"]
        return seen[cfg]

    best = min((dataclasses.replace(base, horizon=h, blocks=b) for h, b in STRUCTURES.values()),
               key=lambda cfg: score("1 structure", cfg))
    best = min((dataclasses.replace(best, Q=(best.Q[0], qv), R=rr) for qv in (0.1, 1.0, 10.0)
                for rr in (1e-3, 1e-2, 1e-1)), key=lambda cfg: score("2 Q_vel, R", cfg))
    min((dataclasses.replace(best, terminal="none") if tw == 0.0 else
         dataclasses.replace(best, terminal="soft", terminal_weight=tw) for tw in (0.0, 1e2, 1e3, 1e4)),
        key=lambda cfg: score("3 terminal weight", cfg))
    return pd.DataFrame(rows).sort_values("mean_x_bound", kind="stable").reset_index(drop=True)


def tracking_table(n_steps: int = 2000, seeds=TEST_SEEDS, log=print) -> tuple[pd.DataFrame, dict]:
    """Every row of :data:`ROWS` and the bound on the held-out references; one row per (configuration, mode,
    seed), and the seed-0 trajectories for the figure."""
    configs = _ablation()
    skip = int(round(SKIP_S / DT))
    extra = max(int(round(c.horizon * c.ts / DT)) for c in configs.values())
    out, curves = [], {}
    for s in seeds:
        r, rd, q0 = moving_reference(s, n_steps, extra=extra)
        t0 = time.perf_counter()
        bound = best_tracking(r[:n_steps + 1], q0, np.zeros(q0.size), dt=DT, start=skip + 1)
        log(f"  seed {s}: bound RMS {bound.rms:.5f} rad ({time.perf_counter() - t0:.0f} s, OSQP)")
        out.append({"config": "bound (OSQP, whole future known)", "mode": "offline", "seed": s,
                    **errors(bound.q, r, skip, bound.q), "max_violation": bound.max_violation})
        if s == seeds[0]:
            curves["reference"], curves["bound"] = r[:n_steps + 1], bound.q
        for name, prev in ROWS:
            res = track(configs[name], r, rd, q0, n_steps, prev)
            mode = "preview" if prev else "causal"
            ms = 1000.0 * res["seconds"]
            row = {"config": name, "mode": mode, "seed": s, **errors(res["q"], r, skip, bound.q),
                   "median_ms": float(np.median(ms)), "p90_ms": float(np.percentile(ms, 90)),
                   "p99_ms": float(np.percentile(ms, 99)),
                   **{k: res[k] for k in ("max_violation", "max_abs_qdot", "max_abs_u", "fallback",
                                          "terminal_warnings", "terminal_flagged")}}
            out.append(row)
            log(f"  seed {s} {name} ({mode}): RMS {row['rms_joint_rad']:.5f} rad, {row['rms_tool_mm']:.1f} mm, "
                f"median {row['median_ms']:.3f} ms")
            if s == seeds[0]:
                curves[f"{name} ({mode})"] = res["q"]
    return pd.DataFrame(out), curves


#: the lockstep timing's controllers: (row name, preview)
TIMING_ROWS = [("seed", False), ("seed (direction newton)", False), ("tracking", True), ("tracking", False),
               ("tracking_hard", True)]


def timing(n_steps: int = 2000, seed: int = TEST_SEEDS[0], rows=TIMING_ROWS) -> pd.DataFrame:
    """Solve time per 50 Hz step of several controllers side by side: every controller runs its own closed loop
    on the same reference, all advanced together step by step (the order rotating every step), so a busy
    machine slows them alike. One row per controller: median / p90 / p99 ms of :meth:`JointMPC.step` (6
    joints), the mean ALM (outer) and inner iterations per step."""
    configs = {**_ablation(), "seed (direction newton)": dataclasses.replace(preset("seed"), direction="newton")}
    extra = max(int(round(configs[n].horizon * configs[n].ts / DT)) for n, _ in rows)
    r, rd, q0 = moving_reference(seed, n_steps, extra=extra)
    loops = []
    for name, prev in rows:
        cfg = configs[name]
        stages = int(round(cfg.ts / DT)) * np.arange(cfg.horizon + 1)
        loops.append({"name": name, "prev": prev, "mpc": JointMPC(cfg, n_joints=q0.size), "stages": stages,
                      "q": q0.copy(), "v": np.zeros(q0.size), "s": np.empty(n_steps), "outer": np.empty(n_steps),
                      "inner": np.empty(n_steps)})
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # the hard terminal's once-only note
        for i in range(n_steps):
            for k in range(len(loops)):
                lp = loops[(i + k) % len(loops)]
                st = lp["stages"]
                qr, vr = (r[i + st].T, rd[i + st].T) if lp["prev"] else (r[i], rd[i])
                t0 = time.perf_counter()
                try:
                    a = lp["mpc"].step(lp["q"], lp["v"], qr, vr)
                    sol = lp["mpc"].last_solution
                except SolverNotConverged as e:
                    sol, a = e.solution, safe_stop(lp["v"], lp["mpc"].config.qddot_max, DT)
                lp["s"][i] = time.perf_counter() - t0
                lp["outer"][i], lp["inner"][i] = sol.outer_iters, sol.inner_iters
                lp["q"], lp["v"] = lp["q"] + lp["v"] * DT + 0.5 * DT * DT * a, lp["v"] + a * DT
    out = []
    for lp in loops:
        ms = 1000.0 * lp["s"]
        out.append({"config": lp["name"], "mode": "preview" if lp["prev"] else "causal", "steps": n_steps,
                    "median_ms": float(np.median(ms)), "p90_ms": float(np.percentile(ms, 90)),
                    "p99_ms": float(np.percentile(ms, 99)), "mean_outer": float(lp["outer"].mean()),
                    "mean_inner": float(lp["inner"].mean())})
    return pd.DataFrame(out)


def summarise(df: pd.DataFrame) -> pd.DataFrame:
    """Mean over seeds per (config, mode), with the ratio to the bound (pooled joint RMS and tool RMS, seed by
    seed, then averaged) and to the reference (the RMS of the reference's own motion about its mean)."""
    bound = df[df["mode"] == "offline"].set_index("seed")
    d = df.copy()
    d["x_bound_joint"] = d["rms_joint_rad"].to_numpy() / bound.loc[d["seed"], "rms_joint_rad"].to_numpy()
    d["x_bound_tool"] = d["rms_tool_mm"].to_numpy() / bound.loc[d["seed"], "rms_tool_mm"].to_numpy()
    cols = ["rms_joint_rad", "rms_vs_bound_rad", "x_bound_joint", "rms_max_joint_rad", "rms_tool_mm", "x_bound_tool",
            "median_ms", "p90_ms", "p99_ms", "max_violation", "max_abs_qdot", "max_abs_u", "fallback",
            "terminal_warnings", "terminal_flagged"]
    cols = [c for c in cols if c in d.columns]
    agg = {c: ("max" if c in ("max_violation", "max_abs_qdot", "max_abs_u", "p90_ms", "p99_ms") else
               "sum" if c in ("fallback", "terminal_warnings", "terminal_flagged") else "mean") for c in cols}
    order = {name: i for i, name in enumerate(["bound (OSQP, whole future known)"] + list(_ablation()))}
    g = d.groupby(["config", "mode"], sort=False).agg(agg).reset_index()
    g["_o"] = g["config"].map(order) + 0.5 * (g["mode"] == "causal")
    return g.sort_values("_o").drop(columns="_o").reset_index(drop=True)


def draw(curves: dict, path: Path, joint: int, n_show: int) -> Path:
    """Reference, bound and each configuration (with preview) for one joint over time; below, the error."""
    fig = new_figure((10, 6.5))
    top, bottom = fig.subplots(2, 1, sharex=True)
    t = np.arange(n_show) * DT
    ref = curves["reference"][:n_show, joint]
    top.plot(t, ref, color="black", lw=2.2, label="reference")
    for name, q in curves.items():
        if name == "reference":
            continue
        style = {"color": "tab:gray", "lw": 1.8, "ls": "--"} if name == "bound" else {"lw": 1.0}
        if name == "bound" or name.endswith("(preview)") or name.startswith(("seed (", "tracking (")):
            top.plot(t, q[:n_show, joint], label=name, **style)
            bottom.plot(t, 1000.0 * (q[:n_show, joint] - ref), label=name, **style)
    for ax in (top, bottom):  # the start-up the table (and the bound's objective) leaves out: the bound is free there
        ax.axvspan(0.0, SKIP_S, color="0.93", zorder=0)
    top.set_ylabel(f"joint {joint + 1} (rad)")
    bottom.set_ylabel("q - reference (mrad)")
    bottom.set_xlabel("time (s), held-out seed 0")
    bottom.set_ylim(-150, 150)
    top.legend(fontsize=7, ncol=3, loc="upper right")
    top.set_title("Joint MPC on the moving reference: presets vs the offline bound (OSQP); shaded: the 2 s "
                  "start-up, not counted", fontsize=10)
    fig.tight_layout()
    return save_figure(fig, path, dpi=120)


def main(argv: list[str] | None = None) -> int:
    """``hriml-bench mpc-tracking``: tune on seeds 100-104, report on 0-2, write ``experiments/mpc/``."""
    ap = argparse.ArgumentParser(prog="hriml-bench mpc-tracking", description=__doc__.split("\n\n")[0])
    ap.add_argument("--steps", type=int, default=2000, help="control steps (50 Hz) per held-out run")
    ap.add_argument("--tune-steps", type=int, default=1000, help="control steps per tuning run")
    ap.add_argument("--no-tune", action="store_true", help="skip the tuning grid (keep tuning.csv as it is)")
    ap.add_argument("--out", default="experiments/mpc", help="output folder")
    args = ap.parse_args(argv)
    if args.steps < 200 or args.tune_steps < 200:
        print("hriml-bench mpc-tracking: --steps and --tune-steps must be >= 200 (2 s start-up + 2 s)",
              file=sys.stderr)
        return 2
    out = Path(args.out)
    t0 = time.perf_counter()
    if not args.no_tune:
        grid = tune(args.tune_steps)
        tr = preset("tracking")
        chosen = grid.iloc[0]
        same = ((int(chosen["horizon"]), chosen["blocks"], chosen["Q_pos"], chosen["Q_vel"], chosen["R"],
                 chosen["terminal"], chosen["terminal_weight"])
                == (tr.horizon, str(tr.blocks), *tr.Q, tr.R, tr.terminal,
                    tr.terminal_weight if tr.terminal != "none" else 0.0))
        write_table(grid, out, "tuning", f"Tracking preset: tuned on seeds {list(TUNING_SEEDS)} only "
                    f"(preview, {args.tune_steps} steps each)",
                    [f"Fixed: stages of ts = {tr.ts} s, reference '{tr.reference}', inner '{tr.inner}', penalty0 "
                     f"{tr.penalty0:g}; searched in three stages (structure, then Q_vel and R, then the terminal "
                     "weight), each at the best of the one before, from Q = (1000, 1), R = 0.01, soft terminal "
                     "1000 (tune's docstring).",
                     "Ranked by mean_x_bound: the mean over the tuning seeds of the pooled joint RMS (after 2 s) "
                     "over that reference's offline bound.",
                     "The held-out seeds " + f"{list(TEST_SEEDS)} are not used here.",
                     "The preset 'tracking' in hriml.robot.mpc " + ("is the first row." if same else
                                                                    "is NOT the first row: update it."),
                     f"Regenerate: `hriml-bench mpc-tracking` ({time.perf_counter() - t0:.0f} s for this grid)."])
        print(f"tuning: best {chosen.to_dict()}; preset 'tracking' {'matches' if same else 'DIFFERS'}",
              flush=True)
    df, curves = tracking_table(args.steps)
    summary = summarise(df)
    notes = [f"Held-out references: seeds {list(TEST_SEEDS)} of the moving scenario ({args.steps} steps at 50 Hz); "
             "errors after a 2 s start-up; mean over seeds (x_bound: ratio to the bound seed by seed, averaged; "
             "rms_vs_bound_rad: RMS of q minus the bound's own trajectory).",
             "preview: the reference over the MPC's horizon is given (a perfect forecast); causal: only the "
             "current q_ref, qdot_ref.",
             "Timing: median / p90 / p99 of JointMPC.step per 50 Hz step (6 joints), the rows one after another in"
             " one run on a shared 2-core machine (upper bounds under load; tracking_timing.md: side by side in "
             "lockstep).",
             f"Regenerate: `hriml-bench mpc-tracking` ({time.perf_counter() - t0:.0f} s)."]
    write_table(summary, out, "tracking", "Joint MPC tracking vs the offline bound", notes)
    write_table(df, out, "tracking_runs", "Joint MPC tracking: every run (config, mode, held-out seed)", notes[:1])
    draw(curves, out / "tracking.png", joint=_worst_joint(curves), n_show=min(args.steps + 1, 750))
    tm = timing(args.steps)
    write_table(tm, out, "tracking_timing", "Joint MPC solve time per 50 Hz step, side by side (lockstep)",
                [f"Held-out seed {TEST_SEEDS[0]} of the moving scenario, {args.steps} steps; every controller its "
                 "own closed loop, all advanced together step by step (order rotating), so load slows them alike.",
                 f"Machine: {cpu_model()}, {os.cpu_count()} cores, shared with other jobs; Python "
                 f"{platform.python_version()}, NumPy {np.__version__}.",
                 f"Regenerate: `hriml-bench mpc-tracking` ({time.perf_counter() - t0:.0f} s)."])
    with pd.option_context("display.width", 250, "display.max_columns", 40):
        print(summary.to_string(index=False))
        print(tm.to_string(index=False))
    print(f"wrote {out}/tracking.{{csv,md}}, tracking_runs.{{csv,md}}, tracking_timing.{{csv,md}}, "
          f"tuning.{{csv,md}}, tracking.png "
          f"({time.perf_counter() - t0:.0f} s)")
    return 0


def _worst_joint(curves) -> int:
    """The joint where the bound's error is largest (where the limits bind)."""
    return int(np.argmax(np.abs(curves["bound"] - curves["reference"]).max(axis=0)))


if __name__ == "__main__":
    sys.exit(main())
