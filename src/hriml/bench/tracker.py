"""Seed 002 §5.3 / Table III on synthetic rooms: identity switches of the greedy 3D skeleton tracker.

The table regenerator of :mod:`hriml.perception.tracking_eval` (the rooms, the corruption presets, the
motmetrics scoring): every preset x motion compensation x tau x people x seed scored
(:func:`run_table3`), summed over seeds next to the seed's Table III (:func:`_summary`), and the tracker's
per-frame time (:func:`time_tracker`).

    hriml-bench tracker                                     # --preset both --seeds 0 1 2 --frames 3000
    hriml-bench tracker --seeds 0 --frames 600 --out /tmp/tracker
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import pandas as pd

from hriml.files import atomic_write_text
from hriml.perception.skeleton_tracker import SkeletonTracker
from hriml.perception.tracking_eval import CAUSES, PRESETS, corrupt, evaluate, make_room_sequence

__all__ = ["SEED_TABLE3", "time_tracker", "run_table3", "main"]

SEED_TABLE3 = {  # seed 002 Table III: (tau, people) -> (F, IDS, Norm. IDS)
    (30, 2): (3000, 0, 0.0),
    (30, 3): (3000, 3, 3.3e-4),
    (30, 4): (3000, 5, 4.1e-4),
    (60, 2): (3000, 0, 0.0),
    (60, 3): (3000, 1, 1.1e-4),
    (60, 4): (3000, 1, 8.3e-5),
}


def time_tracker(n_people: int = 4, n_frames: int = 3000, tau: int = 60, seed: int = 0, repeats: int = 3,
                 preset: str = "stress", motion_compensation: bool = False) -> dict:
    """Per-frame ``update`` time (ms) on a corrupted ``n_people`` room, best of ``repeats`` full runs."""
    seq = corrupt(make_room_sequence(n_people, seed, n_frames), seed, **PRESETS[preset])
    tr = SkeletonTracker(tau=tau, motion_compensation=motion_compensation)
    best = []
    for _ in range(repeats):
        tr.reset()
        t = np.empty(n_frames)
        for k, f in enumerate(seq.frames):
            t0 = time.perf_counter()
            tr.update(f)
            t[k] = time.perf_counter() - t0
        best.append(t)
    runs = [x.mean() for x in best]
    t = best[int(np.argmin(runs))]
    return {"preset": preset, "motion_compensation": motion_compensation, "people": n_people, "tau": tau,
            "ms_mean": float(t.mean() * 1e3), "ms_p95": float(np.percentile(t, 95) * 1e3),
            "ms_max": float(t.max() * 1e3)}


def run_table3(people=(2, 3, 4), taus=(30, 60), seeds=(0, 1, 2), n_frames: int = 3000,
               presets: Sequence[str] = ("seed_like", "stress"), motion_compensation=(False, True)) -> pd.DataFrame:
    """One row per preset x motion_compensation x tau x people x seed."""
    rows = []
    for preset in presets:
        for n in people:
            for seed in seeds:
                seq = corrupt(make_room_sequence(n, seed, n_frames), seed, **PRESETS[preset])
                for mc in motion_compensation:
                    for tau in taus:
                        r = evaluate(SkeletonTracker(tau=tau, motion_compensation=mc), seq)
                        rows.append({"preset": preset, "motion_compensation": mc, "tau": tau, "people": n,
                                     "seed": seed, **r,
                                     "occluded_person_frames": seq.meta["occluded_person_frames"],
                                     "missed_person_frames": seq.meta["missed_person_frames"]})
    return pd.DataFrame(rows)


def _summary(df: pd.DataFrame) -> pd.DataFrame:
    keys = ["preset", "motion_compensation", "tau", "people"]
    g = df.groupby(keys, sort=False)
    causes = {f"ids_{c}": (f"ids_{c}", "sum") for c in CAUSES}
    out = g.agg(F=("F", "sum"), TP=("TP", "first"), IDS=("IDS", "sum"), IDS_per_seq=("IDS", "mean"), **causes,
                missed_pct=("missed_person_frames", "sum"), MOTA=("MOTA", "mean"), IDF1=("IDF1", "mean"),
                n_ids=("n_ids", "mean"), ms_per_frame=("ms_per_frame", "mean")).reset_index()
    out["missed_pct"] = 100.0 * out["missed_pct"] / (out["TP"] * out["F"])
    out["norm_IDS"] = out["IDS"] / out["TP"] / out["F"]
    out["seed_IDS"] = [SEED_TABLE3[(a, b)][1] for a, b in zip(out["tau"], out["people"])]
    out["seed_norm_IDS"] = [SEED_TABLE3[(a, b)][2] for a, b in zip(out["tau"], out["people"])]
    out["meets_seed"] = out["norm_IDS"] <= out["seed_norm_IDS"]
    return out.sort_values(keys, kind="stable").reset_index(drop=True)


def _md(df: pd.DataFrame) -> str:
    """Markdown table: integers as integers, normalised IDS in scientific notation, others 3 digits."""
    d = df.copy()
    for c in d.columns:
        if pd.api.types.is_bool_dtype(d[c]) or not pd.api.types.is_numeric_dtype(d[c]):
            d[c] = d[c].astype(str)
        elif pd.api.types.is_integer_dtype(d[c]):
            d[c] = d[c].astype(str)
        elif "norm" in c:
            d[c] = [f"{v:.2e}" for v in d[c]]
        else:
            d[c] = [f"{v:.3g}" for v in d[c]]
    return d.to_markdown(index=False, disable_numparse=True)


def main(argv: Sequence[str] | None = None) -> None:
    """``hriml-bench tracker``: the runs, their summary and the per-frame timing -> ``table3*.csv``,
    ``timing.csv`` and ``table3.md`` in ``--out``; prints the markdown."""
    ap = argparse.ArgumentParser(prog="hriml-bench tracker", description=__doc__.split("\n")[0])
    ap.add_argument("--out", default="experiments/tracker")
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    ap.add_argument("--frames", type=int, default=3000)
    ap.add_argument("--preset", choices=[*PRESETS, "both"], default="both",
                    help="corruption preset (see PRESETS); both = seed_like and stress")
    a = ap.parse_args(argv)
    presets = ("seed_like", "stress") if a.preset == "both" else (a.preset,)
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    df = run_table3(seeds=a.seeds, n_frames=a.frames, presets=presets)
    summ = _summary(df)
    timing = pd.DataFrame([time_tracker(n, a.frames, tau, preset=presets[0], motion_compensation=mc)
                           for mc in (False, True) for n in (2, 3, 4) for tau in (30, 60)])
    atomic_write_text(out / "table3_per_seed.csv", df.to_csv(index=False))
    atomic_write_text(out / "table3.csv", summ.to_csv(index=False))
    atomic_write_text(out / "timing.csv", timing.to_csv(index=False))
    md = ["# Table III (synthetic): identity switches of the greedy 3D skeleton tracker", "",
          f"{len(a.seeds)} seeds x {a.frames} frames at 30 FPS per row (F summed over seeds); "
          "Norm. IDS = IDS / TP / F (seed's definition). seed_* = the seed's Table III (one 3000-frame real "
          "sequence); meets_seed = norm_IDS <= seed_norm_IDS. ids_* = identity changes by cause "
          "(tracking_eval.switch_causes); missed_pct = person-frames with no detection. "
          "motion_compensation = SkeletonTracker option (False = the seed's Algorithm 2).", "",
          _md(summ), "", f"## Per-frame tracker time (ms, this CPU, best of 3 runs, preset {presets[0]})", "",
          _md(timing), ""]
    atomic_write_text(out / "table3.md", "\n".join(md))
    print("\n".join(md))

