"""Table V of the context-aware MHRI seed (``../shared/seeds/002_4aff0bbf65384545.txt`` §5.6, the team metrics of
the multi-human tasks) and the safety rates of §5.6.3, from the simulation of :mod:`hriml.sim.multihuman`.

Regenerate: ``hriml-bench multihuman [--seeds 0 1 2] [--blocks 6] [--trajectories 20] [--out experiments/multihuman]``
writes ``table5.{csv,md}`` (mean and SD over the seeds), ``table5_seed.{csv,md}`` (the seed's Table V as printed)
and ``safety.{csv,md}``.

Hand-written: the aggregation and the tables; the trials are :func:`hriml.sim.multihuman.run_task`'s.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import pandas as pd

from hriml.sim.multihuman import TASKS, run_task
from hriml.tables import write_table

__all__ = ["ROWS", "SEED_SAFETY", "SEED_TABLE_V", "main", "table_v"]

ROWS = {"autonomous": "Autonomous", "operator_nonoperator": "An operator & a non-operator",
        "multi_operator": "Multi-operator"}
SEED_TABLE_V = {"autonomous": (1, 208, 0.62, 0.0, 0.38, 0.38),
                "operator_nonoperator": (1, 258, 0.57, 0.15, 0.28, 0.20),
                "multi_operator": (1, 210, 0.44, 0.31, 0.25, 0.0)}
SEED_SAFETY = {"safety_static": 0.96, "safety_dynamic": 0.90}
_TEAM_METRICS = ("effectiveness", "efficiency_s", "h_idle", "r_idle", "c_act", "i_del")


def table_v(seeds=(0, 1, 2), n_blocks: int = 6, n_trajectories: int = 20, progress=None, **kw):
    """Table V (team metrics, mean and SD over ``seeds``) and the safety rates, as two DataFrames."""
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
            safety.append(_safety_row(task, m, len(seeds)))
        else:
            rows.append(_team_row(task, m, len(seeds)))
    return pd.DataFrame(rows), pd.DataFrame(safety)


def _sd(column: pd.Series) -> float:
    return column.std(ddof=1) if len(column) > 1 else 0.0


def _safety_row(task: str, m: pd.DataFrame, n_seeds: int) -> dict:
    """One row of the safety table from a safety task's trials ``m`` (one row of metrics per seed)."""
    return {"trial": task.replace("safety_", ""), "safety_rate": m["safety_rate"].mean(), "sd": _sd(m["safety_rate"]),
            "trajectories": int(m["trajectories"].sum()), "timeouts": int(m["timeouts"].sum()),
            "contacts": int(m["contacts"].sum()), "closest_m": float(m["closest_m"].min()),
            "seed_paper": SEED_SAFETY[task], "seeds": n_seeds}


def _team_row(task: str, m: pd.DataFrame, n_seeds: int) -> dict:
    """One row of Table V (mean and SD of each team metric) from a collaboration task's trials ``m``."""
    row = {"trial": ROWS[task]}
    for key in _TEAM_METRICS:
        row[key] = m[key].mean()
        row[key + "_sd"] = _sd(m[key])
    row.update({"seeds": n_seeds, "solve_ms_mean": m["solve_ms_mean"].mean(),
                "not_converged_steps": int(m["not_converged_steps"].sum())})
    return row


def main(argv=None) -> int:
    """``hriml-bench multihuman [--seeds 0 1 2] [--out experiments/multihuman]``: Table V + safety."""
    ap = argparse.ArgumentParser(prog="hriml-bench multihuman", description=main.__doc__)
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    ap.add_argument("--blocks", type=int, default=6)
    ap.add_argument("--trajectories", type=int, default=20)
    ap.add_argument("--out", type=Path, default=Path("experiments/multihuman"))
    a = ap.parse_args(argv)
    tv, sf = table_v(a.seeds, a.blocks, a.trajectories, progress=lambda s: print(s, flush=True))
    seed_rows = [{"trial": ROWS[k], **dict(zip(_TEAM_METRICS, v))} for k, v in SEED_TABLE_V.items()]
    write_table(tv, a.out, "table5", "Multi-human tasks: team metrics (seed 002 Table V layout)",
                [f"mean (and SD) over seeds {a.seeds}, {a.blocks} blocks per trial; shares of the trial's duration",
                 "command: hriml-bench multihuman " + " ".join(sys.argv[1:] if argv is None else argv)])
    write_table(pd.DataFrame(seed_rows), a.out, "table5_seed", "Seed 002 Table V as printed (for comparison)")
    write_table(sf, a.out, "safety", "Multi-human safety: share of safe robot trajectories (seed 002 §5.6.3)",
                [f"{a.trajectories} trajectories per seed; safe = goal reached within the timeout and never closer "
                 "than 5 cm to a joint"])
    print((a.out / "table5.md").read_text())
    print((a.out / "safety.md").read_text())
    return 0
