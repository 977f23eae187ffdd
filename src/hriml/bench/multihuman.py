"""The multi-human tasks of the context-aware MHRI seed (``../shared/seeds/002_4aff0bbf65384545.txt`` §5.6): Table V
(team metrics), the safety of every task and stress scenario read from body and link capsules, and the first-order
filter's effect, from the simulation of :mod:`hriml.sim.multihuman`.

Regenerate: ``hriml-bench multihuman [--seeds 0 1 2] [--blocks 3] [--trajectories 8] [--cnn <pose3d.onnx>
[--action-model <action_classifier.pt>]] [--mpc seed] [--out experiments/multihuman]`` writes

- ``safety.{csv,md}``: one row per scenario and perception (:data:`SCENARIOS`; noisy truth, and the CNN chain
  with ``--cnn``): the seed's safety rate beside the separation, contacts, time inside the ISO/TS 15066
  protective separation distance and the robot's speed near a person (definitions:
  :mod:`hriml.sim.separation`; aggregation: :func:`summarise`);
- ``filter.{csv,md}``: every scenario with and without Eq. 23's filter (noisy truth, the same seeds): jerk,
  the tool's lag behind the IK reference, separation, time;
- ``table5.{csv,md}`` (Table V layout, noisy truth, the whole Fig. 7 pipeline), ``table5_seed.{csv,md}`` (the
  seed's Table V as printed) and ``runs.csv`` (every trial's metrics).

Hand-written: the scenario list, the aggregation and the tables; the trials are :func:`run_task`'s, the CNN chain
:class:`hriml.sim.perception_replay.ChainPerception`'s.
"""

from __future__ import annotations

import argparse
import os
import sys
from importlib import resources
from pathlib import Path

import pandas as pd
import yaml

from hriml.files import atomic_write_text
from hriml.machine import cpu_model
from hriml.sim.multihuman import run_task
from hriml.sim.perception_replay import TASK_OPERATORS, ChainPerception, build_chain
from hriml.sim.separation import pairs_text, parse_pairs
from hriml.tables import write_table

__all__ = ["ROWS", "SCENARIOS", "SEED_SAFETY", "SEED_TABLE_V", "main", "run_scenarios", "summarise", "table_v"]

ROWS = {"autonomous": "Autonomous", "operator_nonoperator": "An operator & a non-operator",
        "multi_operator": "Multi-operator"}
SEED_TABLE_V = {"autonomous": (1, 208, 0.62, 0.0, 0.38, 0.38),
                "operator_nonoperator": (1, 258, 0.57, 0.15, 0.28, 0.20),
                "multi_operator": (1, 210, 0.44, 0.31, 0.25, 0.0)}
SEED_SAFETY = {"safety_static": 0.96, "safety_dynamic": 0.90}
#: the seed's definition (§5.6.2 (1) and §5.6.3), quoted under the safety table
SEED_SAFETY_DEFINITION = ('"Safety rate: the percentage of trajectories that the robot can safely avoid human '
                          'interference" (§5.6.2); "the safety efficiency is measured by the ratio between the number '
                          'of obstacle avoidance paths and the total running trajectories of the robot" (§5.6.3)')
#: scenario -> (task, run_task overrides)
SCENARIOS = {
    "static": ("safety_static", {}),
    "dynamic": ("safety_dynamic", {}),
    "step_in": ("safety_step_in", {}),
    "crossing": ("safety_crossing", {}),
    "dynamic, dropout 0.5 s": ("safety_dynamic", {"dropout_s": 0.5}),
    "step_in, dropout 0.5 s": ("safety_step_in", {"dropout_s": 0.5}),
    "step_in, dropout 0.5 s, no memory": ("safety_step_in", {"dropout_s": 0.5, "guard": False}),
    "autonomous": ("autonomous", {}),
    "operator_nonoperator": ("operator_nonoperator", {}),
    "multi_operator": ("multi_operator", {}),
}
FILTER_SCENARIOS = ("static", "dynamic", "step_in", "crossing", "autonomous", "operator_nonoperator",
                    "multi_operator")
_TEAM_METRICS = ("effectiveness", "efficiency_s", "h_idle", "r_idle", "c_act", "i_del")
_MEAN = ("safety_rate", "traj_s_mean", "contact_s", "psd_share", "psd_measured_share", "near_share", "stopped_s",
         "jerk_rms", "ref_gap_rms_m", "duration_s", *_TEAM_METRICS)
_SUM = ("trajectories", "timeouts", "contacts_5cm", "contacts")
_MIN = ("closest_m", "sep_min_m")
_MAX = ("v_near_max_mps", "v_max_mps")


def _chain_settings() -> dict:
    """The CNN chain's settings of ``conf/scenario/multihuman_perception.yaml`` (tracker, association, camera)."""
    text = (resources.files("hriml.conf") / "scenario" / "multihuman_perception.yaml").read_text()
    return yaml.safe_load(text)


def _hook(task: str, seed: int, cnn: str | None, action_model: str | None):
    """``None`` (noisy truth) or a fresh CNN-chain perception hook for ``task``."""
    if cnn is None:
        return None
    scn = {**_chain_settings(), "maps": "cnn", "pose3d_model": str(cnn), "action_model": action_model}
    return ChainPerception(build_chain(scn, TASK_OPERATORS[task] if action_model else 0), seed=seed)


def _run(scenario: str, seed: int, cnn, action_model, filter_on: bool, sizes: dict, mpc: str) -> dict:
    task, overrides = SCENARIOS[scenario]
    kw = {**sizes, **overrides, "mpc": mpc}
    if not filter_on:
        kw["filter_alpha"] = None
    res = run_task(task, seed=seed, perception=_hook(task, seed, cnn, action_model), **kw)
    m = dict(res.metrics)
    dur = m["duration_s"]
    m.update(psd_share=m["psd_s"] / dur, psd_measured_share=m["psd_measured_s"] / dur, near_share=m["near_s"] / dur,
             stopped_s=m["stopped_steps"] * kw.get("dt", 0.02))
    return {"scenario": scenario, "task": task, "perception": "CNN chain" if cnn else "noisy truth",
            "filter": filter_on, "seed": seed, "wall_s": res.seconds, **m}


_KEY = ("scenario", "perception", "filter", "seed", "n_trajectories", "n_blocks", "max_time_s", "mpc")


def run_scenarios(plan: list[tuple], progress=None, done: pd.DataFrame | None = None,
                  save: Path | None = None) -> pd.DataFrame:
    """Every trial of ``plan`` (``(scenario, seed, cnn, action_model, filter_on, sizes, mpc)`` tuples): one row of
    metrics per trial. Trials already in ``done`` (same :data:`_KEY`) are taken from it; with ``save``, the rows
    so far are written there (atomically) after every trial, so an interrupted run resumes."""
    rows, have = [], {} if done is None else {tuple(r[k] for k in _KEY): r for r in done.to_dict("records")}
    for scenario, seed, cnn, action_model, filter_on, sizes, mpc in plan:
        key = (scenario, "CNN chain" if cnn else "noisy truth", filter_on, seed, sizes["n_trajectories"],
               sizes["n_blocks"], sizes["max_time_s"], mpc)
        row = have.get(key) or {**_run(scenario, seed, cnn, action_model, filter_on, sizes, mpc), **sizes, "mpc": mpc}
        rows.append(row)
        if save is not None and key not in have:
            atomic_write_text(save, pd.DataFrame(rows).to_csv(index=False))
        if progress and key not in have:
            progress(f"{row['scenario']} | {row['perception']} | filter {row['filter']} | seed {row['seed']}: "
                     f"sep_min {row['sep_min_m']} contacts {row['contacts']} ({row['wall_s']:.0f} s)")
    return pd.DataFrame(rows)


def summarise(runs: pd.DataFrame, keys=("scenario", "perception", "filter")) -> pd.DataFrame:
    """Per group of trials (one per seed): the mean of shares, times and rates, the sum of counts, the minimum of
    the closest distances, the maximum of the speeds; ``seeds`` the number of trials, ``safety_rate_sd`` over them."""
    out = []
    for key, g in runs.groupby(list(keys), sort=False):
        row = dict(zip(keys, key))
        row["seeds"] = len(g)
        for c in _MEAN:
            if c in g and g[c].notna().any():
                row[c] = float(g[c].mean())
        if "safety_rate" in row:
            row["safety_rate_sd"] = float(g["safety_rate"].std(ddof=1)) if len(g) > 1 else 0.0
        for c in _SUM:
            if c in g and g[c].notna().any():
                row[c] = int(g[c].sum())
        for c in _MIN:
            if c in g and g[c].notna().any():
                row[c] = float(g[c].min())
        for c in _MAX:
            if c in g and g[c].notna().any():
                row[c] = float(g[c].max())
        if "contact_pairs" in g:  # robot capsule / body capsule at the contact onsets, summed over the seeds
            total: dict[str, int] = {}
            for text in g["contact_pairs"]:
                for k, v in parse_pairs(text).items():
                    total[k] = total.get(k, 0) + v
            row["contact_pairs"] = pairs_text(total)
        out.append(row)
    return pd.DataFrame(out)


def _safety_table(s: pd.DataFrame) -> pd.DataFrame:
    cols = ["scenario", "perception", "seeds", "safety_rate", "safety_rate_sd", "seed_paper", "trajectories",
            "timeouts", "contacts_5cm", "closest_m", "sep_min_m", "contacts", "contact_s", "psd_share",
            "psd_measured_share", "near_share", "v_near_max_mps", "stopped_s", "duration_s", "contact_pairs"]
    s = s.copy()
    s["seed_paper"] = [SEED_SAFETY.get(SCENARIOS[k][0]) for k in s["scenario"]]
    return s[[c for c in cols if c in s]]


def _filter_table(s: pd.DataFrame) -> pd.DataFrame:
    cols = ["scenario", "filter", "seeds", "jerk_rms", "ref_gap_rms_m", "sep_min_m", "contacts", "psd_measured_share",
            "v_near_max_mps", "safety_rate", "traj_s_mean", "efficiency_s"]
    s = s.copy()
    s["filter"] = s["filter"].map({True: "Eq. 23 (alpha 0.717)", False: "none"})
    return s[[c for c in cols if c in s]]


def table_v(runs: pd.DataFrame) -> pd.DataFrame:
    """Table V (team metrics, mean and SD over the seeds) from the collaboration trials of ``runs``."""
    rows = []
    for task, name in ROWS.items():
        g = runs[(runs["scenario"] == task) & (runs["perception"] == "noisy truth") & runs["filter"]]
        if not len(g):
            continue
        row = {"trial": name}
        for key in _TEAM_METRICS:
            row[key] = g[key].mean()
            row[key + "_sd"] = g[key].std(ddof=1) if len(g) > 1 else 0.0
        row.update({"seeds": len(g), "solve_ms_mean": g["solve_ms_mean"].mean(),
                    "not_converged_steps": int(g["not_converged_steps"].sum())})
        rows.append(row)
    return pd.DataFrame(rows)


def _plan(a) -> list[tuple]:
    """The trials: every scenario on noisy truth with the filter, the filter scenarios without it, and with ``--cnn``
    the CNN scenarios on the chain (with the filter)."""
    sizes = {"n_trajectories": a.trajectories, "n_blocks": a.blocks, "max_time_s": a.max_time}
    cnn_sizes = {"n_trajectories": a.cnn_trajectories, "n_blocks": a.cnn_blocks, "max_time_s": a.max_time}
    plan = [(sc, s, None, None, True, sizes, a.mpc) for sc in SCENARIOS for s in a.seeds]
    plan += [(sc, s, None, None, False, sizes, a.mpc) for sc in FILTER_SCENARIOS for s in a.seeds]
    if a.cnn:
        plan += [(sc, s, str(a.cnn), a.action_model and str(a.action_model), True, cnn_sizes, a.mpc)
                 for sc in a.cnn_scenarios for s in a.seeds]
    return plan


def _notes(a, seconds: float) -> list[str]:
    return [f"seeds {a.seeds}; noisy truth: {a.trajectories} trajectories (safety) or {a.blocks} blocks "
            f"(collaboration) per seed; CNN chain: {a.cnn_trajectories} / {a.cnn_blocks} per seed"
            + (f", CNN {a.cnn}, action classifier {a.action_model}" if a.cnn else " (no --cnn: no chain rows)"),
            "command: hriml-bench multihuman " + " ".join(a.argv),
            f"trials' wall time {seconds / 60:.1f} min in all on {cpu_model()} ({os.cpu_count()} logical CPUs, "
            f"shared); MPC preset {a.mpc!r}"]


def _write(a, runs: pd.DataFrame, seconds: float) -> None:
    out, notes = a.out, _notes(a, seconds)
    atomic_write_text(out / "runs.csv", runs.to_csv(index=False))
    summ = summarise(runs)
    safety = _safety_table(summ[summ["filter"]])
    write_table(safety, out, "safety", "Multi-human safety: every task and stress scenario (seed 002 §5.6.3)",
                notes + ["safety_rate (the seed's): " + SEED_SAFETY_DEFINITION + "; here: goal reached within 20 s "
                         "and the tool never within 5 cm of a joint (contacts_5cm, closest_m: tool to joint)",
                         "sep_min_m: closest body capsule to robot link capsule over every trial (min over seeds); "
                         "contacts: capsule contact onsets (sum); contact_s: time in contact per trial (mean); "
                         "contact_pairs: robot capsule / body capsule at each contact onset (count over the seeds)",
                         "psd_share: share of the trial inside the ISO/TS 15066 protective separation distance "
                         "(v_h = 1.6 m/s, T_r 0.1 s, T_s 0.3 s, Z_d 0.05 m, Z_r 0.01 m); psd_measured_share: the same "
                         "with the measured approach speed; near_share: share within 0.3 m",
                         "v_near_max_mps: largest robot point speed while a person is within 0.3 m (max over seeds); "
                         "stopped_s: protective stops for stale perception per trial",
                         "guarded people: everyone in safety trials; in collaboration all but the operator "
                         "exchanging an object (and 2 s after)"])
    filt = _filter_table(summ[summ["perception"] == "noisy truth"])
    filt = filt[filt["scenario"].isin(FILTER_SCENARIOS)]
    write_table(filt, out, "filter", "Eq. 23's first-order filter in the Fig. 7 pipeline: with and without",
                notes + ["jerk_rms: RMS tool jerk (m/s^3); ref_gap_rms_m: RMS distance of the tool from where the "
                         "IK's unfiltered reference puts it, over the robot's active steps (lag of filter + MPC)"])
    write_table(table_v(runs), out, "table5", "Multi-human tasks: team metrics (seed 002 Table V layout)",
                notes + ["mean (and SD) over the seeds; shares of the trial's duration; noisy truth, with the filter"])
    seed_rows = [{"trial": ROWS[k], **dict(zip(_TEAM_METRICS, v))} for k, v in SEED_TABLE_V.items()]
    write_table(pd.DataFrame(seed_rows), out, "table5_seed", "Seed 002 Table V as printed (for comparison)")


def main(argv=None) -> int:
    """``hriml-bench multihuman``: the safety, filter and Table V tables of the multi-human tasks."""
    ap = argparse.ArgumentParser(prog="hriml-bench multihuman", description=main.__doc__)
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    ap.add_argument("--blocks", type=int, default=3)
    ap.add_argument("--trajectories", type=int, default=8)
    ap.add_argument("--max-time", type=float, default=240.0, help="the longest a trial may run (simulated s)")
    ap.add_argument("--cnn", type=Path, default=None, help="pose3d .onnx (hriml-export): adds the CNN-chain rows")
    ap.add_argument("--action-model", type=Path, default=None, help="action_classifier.pt: the chain's operators")
    ap.add_argument("--cnn-trajectories", type=int, default=6)
    ap.add_argument("--cnn-blocks", type=int, default=2)
    ap.add_argument("--cnn-scenarios", nargs="+", default=["dynamic", "step_in", "crossing", "dynamic, dropout 0.5 s",
                                                           "autonomous", "operator_nonoperator", "multi_operator"])
    ap.add_argument("--mpc", default="seed", help="the joint MPC's preset (hriml.sim.multihuman.MPC_PRESETS)")
    ap.add_argument("--out", type=Path, default=Path("experiments/multihuman"))
    ap.add_argument("--resume", action="store_true", help="reuse the trials already in <out>/runs.csv")
    a = ap.parse_args(argv)
    a.argv = list(sys.argv[1:] if argv is None else argv)
    unknown = sorted(set(a.cnn_scenarios) - set(SCENARIOS))
    if unknown:
        raise SystemExit(f"--cnn-scenarios: unknown {unknown}; expected some of {list(SCENARIOS)}")
    if a.cnn is not None and not a.cnn.is_file():
        raise SystemExit(f"--cnn {a.cnn}: no such file (an .onnx of hriml-export)")
    a.out.mkdir(parents=True, exist_ok=True)
    done = pd.read_csv(a.out / "runs.csv") if a.resume and (a.out / "runs.csv").is_file() else None
    runs = run_scenarios(_plan(a), progress=lambda s: print(s, flush=True), done=done, save=a.out / "runs.csv")
    _write(a, runs, float(runs["wall_s"].sum()))
    for stem in ("safety", "filter", "table5"):
        print((a.out / f"{stem}.md").read_text())
    return 0
