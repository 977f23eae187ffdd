"""Seed 003 §II-B / §III on simulated office scenes: the people-tracking table, figure and README.

The table regenerator of :mod:`hriml.perception.people_tracking_eval` (scenes, detectors, tracker, motmetrics
scoring): every detector set on every seed's scene (``run_all``), the summary over seeds (``summarise``),
the office-scene figure, the stitched trajectories of the first scene and ``README.md`` with the reading.

    OMP_NUM_THREADS=1 hriml-bench people-tracking --seeds 0 1 2 --duration 120 --people 6 \
        --out experiments/people_tracking
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import pandas as pd

from hriml.data.pedestrians import OfficeScene
from hriml.files import atomic_write_text
from hriml.perception.people_tracking_eval import (
    CLUTTER_RADIUS_M,
    DETECTOR_SETS,
    RunResult,
    run_all,
    summarise,
    write_trajectories,
)
from hriml.tables import new_figure, save_figure

__all__ = ["plot_scene", "main"]


def _md(df: pd.DataFrame) -> str:
    """Markdown table: integers as integers, updates/s without decimals, other floats 3 decimals."""
    d = df.copy()
    for c in d.columns:
        if pd.api.types.is_integer_dtype(d[c]):
            d[c] = d[c].astype(str)
        elif pd.api.types.is_float_dtype(d[c]):
            d[c] = [f"{v:.0f}" if c == "updates_per_s" else f"{v:.3f}" for v in d[c]]
    return d.to_markdown(index=False, disable_numparse=True)

def plot_scene(path: Path, scene: OfficeScene, dets: dict, result: RunResult, title: str) -> None:
    """Ground-truth paths, robot path, detections and tracks of one scene, written atomically as PNG."""
    import matplotlib  # figures only: the colour map of the tracks

    fig = new_figure((11, 7.2))
    ax = fig.subplots()
    for kind, mk in (("desk", "s"), ("kitchen", "D"), ("door", "^"), ("printer", "P")):
        p = scene.pois[kind]
        ax.scatter(p[:, 0], p[:, 1], marker=mk, s=60, facecolors="none", edgecolors="0.5", label=kind)
    ax.scatter(scene.clutter[:, 0], scene.clutter[:, 1], marker="x", c="0.4", s=25, label="clutter (legs)")
    for p in range(scene.n_people):
        ax.plot(scene.positions[p, :, 0], scene.positions[p, :, 1], c="0.75", lw=2.5, zorder=1,
                label="ground truth" if p == 0 else None)
    ax.plot(scene.robot_pose[:, 0], scene.robot_pose[:, 1], c="k", lw=1.5, ls="--", label="robot")
    for name, c in (("leg_detector", "tab:green"), ("upper_body_detector", "tab:red")):
        if name in dets:
            xy = np.concatenate([m.positions for m in dets[name]] + [np.zeros((0, 2))])
            ax.scatter(xy[::2, 0], xy[::2, 1], s=2, c=c, alpha=0.25, zorder=2, label=f"{name} (every 2nd)")
    cmap = matplotlib.colormaps["tab20"]
    for j, (_track, h) in enumerate(sorted(result.track_history.items())):
        ax.plot(h[:, 1], h[:, 2], c=cmap(j % 20), lw=1.0, zorder=3, label="tracks" if j == 0 else None)
    ax.set_xlim(-0.5, 16.5)
    ax.set_ylim(-0.5, 10.5)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_title(title)
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8)
    fig.tight_layout()
    save_figure(fig, path, format="png", dpi=110)

def _reading(summ: pd.DataFrame) -> list[str]:
    """Sentences on the measured table (numbers computed, so the text follows the data)."""
    s = summ.set_index("set")
    lines = []
    if not {"legs", "upper_body", "both_NN", "both_NNJPDA"} <= set(s.index):
        return lines
    best = s["MOTA"].idxmax()
    lines.append(f"- Best MOTA: `{best}` ({s.loc[best, 'MOTA']:.3f}); legs only {s.loc['legs', 'MOTA']:.3f}, "
                 f"upper body only {s.loc['upper_body', 'MOTA']:.3f}, both NN {s.loc['both_NN', 'MOTA']:.3f}, "
                 f"both NNJPDA {s.loc['both_NNJPDA', 'MOTA']:.3f}.")
    lines.append(
        f"- The upper-body detector alone misses most people (FN {s.loc['upper_body', 'FN']} vs "
        f"{s.loc['legs', 'FN']} with legs only): it sees a 58 deg x 5 m cone of the 270 deg x 8 m scored area and "
        "never sees sitting people (seed §IV, Fig. 7(b)). The scored area is the laser's, so the leg detector "
        "alone already covers it; fusion can only add people the laser loses to occlusion or misses inside the "
        f"camera's cone: FN {s.loc['legs', 'FN']} (legs) -> {s.loc['both_NN', 'FN']} (both NN) / "
        f"{s.loc['both_NNJPDA', 'FN']} (both NNJPDA).")
    lines.append(
        f"- False positives: legs only {s.loc['legs', 'FP']}, upper body only {s.loc['upper_body', 'FP']}, both NN "
        f"{s.loc['both_NN', 'FP']}, both NNJPDA {s.loc['both_NNJPDA', 'FP']}; of these within "
        f"{CLUTTER_RADIUS_M} m of a chair/table-leg clutter spot: {s.loc['legs', 'FP_clutter']} / "
        f"{s.loc['upper_body', 'FP_clutter']} / {s.loc['both_NN', 'FP_clutter']} / "
        f"{s.loc['both_NNJPDA', 'FP_clutter']}. The others are tracks near a person (duplicates, or coasting "
        "after a miss or a wrong association) or drifting away: a track is deleted only once var(x) + var(y) > "
        "std_limit^2.")
    lines.append(
        f"- Identity: people entered the scored area {s.loc['legs', 'gt_entries']} times "
        f"({s.loc['legs', 'gt_objects']} people over all seeds, so "
        f"{s.loc['legs', 'gt_entries'] - s.loc['legs', 'gt_objects']} re-entries): the robot turns and drives, "
        "people leave through doors, and the tracker has no re-identification, so every re-entry costs a new track "
        f"and, once matched, an ID switch. ID switches {s.loc['legs', 'IDS']} / {s.loc['upper_body', 'IDS']} / "
        f"{s.loc['both_NN', 'IDS']} / {s.loc['both_NNJPDA', 'IDS']} (legs / upper body / both NN / both NNJPDA) are "
        "of the order of the re-entries, which is also why IDF1 stays far below MOTA.")
    lines.append(
        "- Throughput (detector messages per second of tracker CPU, one core): legs only "
        f"{s.loc['legs', 'updates_per_s']:.0f}, both NN {s.loc['both_NN', 'updates_per_s']:.0f}, both NNJPDA "
        f"{s.loc['both_NNJPDA', 'updates_per_s']:.0f} (NN / NNJPDA = "
        f"{s.loc['both_NN', 'updates_per_s'] / s.loc['both_NNJPDA', 'updates_per_s']:.2f}; the seed: NNJPDA is "
        "'more reliable but also less efficient', §II-B). Upper-body messages are mostly empty, hence cheap. All "
        "are far above the seed's > 30 Hz real-time requirement (§II-E). Timings come from a machine shared with "
        "other jobs: expect +-20 % between runs.")
    return lines


def main(argv: Sequence[str] | None = None) -> None:
    """``hriml-bench people-tracking``: run every detector set on every seed, write ``table*.csv``,
    ``table.md``, ``figures/office_scene.png``, ``trajectories.csv`` and ``README.md`` into ``--out``."""
    ap = argparse.ArgumentParser(prog="hriml-bench people-tracking", description=__doc__.split("\n")[0])
    ap.add_argument("--out", default="experiments/people_tracking")
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    ap.add_argument("--duration", type=float, default=120.0, help="scene length (s)")
    ap.add_argument("--people", type=int, default=6)
    ap.add_argument("--score-hz", type=float, default=10.0)
    ap.add_argument("--gate", type=float, default=1.0, help="motmetrics distance gate (m)")
    ap.add_argument("--sets", nargs="+", default=list(DETECTOR_SETS), choices=list(DETECTOR_SETS))
    a = ap.parse_args(argv)
    if a.duration <= 0:
        ap.error(f"--duration must be positive, got {a.duration}")
    if a.people < 1:
        ap.error(f"--people must be >= 1, got {a.people}")
    out = Path(a.out)
    c0 = time.perf_counter()
    df, first = run_all(a.seeds, a.duration, a.people, a.sets, a.score_hz, a.gate, keep_first=True)
    total = time.perf_counter() - c0
    summ = summarise(df)
    atomic_write_text(out / "table_per_seed.csv", df.to_csv(index=False))
    atomic_write_text(out / "table.csv", summ.to_csv(index=False))
    scene, dets, per_set = first
    fig_set = "both_NNJPDA" if "both_NNJPDA" in per_set else next(iter(per_set))
    plot_scene(out / "figures" / "office_scene.png", scene, dets, per_set[fig_set],
               f"Office scene, seed {a.seeds[0]}: {a.people} people, {a.duration:.0f} s; tracks of {fig_set}")
    n_traj, n_chunks, mean_len = write_trajectories(per_set[fig_set], out / "trajectories.csv")
    cmd = (f"OMP_NUM_THREADS=1 hriml-bench people-tracking --seeds {' '.join(map(str, a.seeds))} "
           f"--duration {a.duration:g} --people {a.people} --out {a.out}")
    st = scene.stats()
    table = _md(summ)
    atomic_write_text(out / "table.md", "\n".join([
        "# People tracking on simulated office scenes (seed 003 §II-B)", "",
        f"{len(a.seeds)} seeds x {a.duration:g} s x {a.people} people; scored at {a.score_hz:g} Hz, gate "
        f"{a.gate:g} m. Means over seeds; IDS, FP, FN, gt_objects, MT, ML, tracks_created summed.", "", table, ""]))
    readme = [
        "# People tracking on simulated office scenes (seed 003)", "",
        "Regenerate (about " + f"{total:.0f}" + " s on one core of this 2-core Intel Xeon):", "", "```", cmd, "```", "",
        "## Setup", "",
        f"- Scenes: `make_office_scene(n_people={a.people}, duration_s={a.duration:g}, seed=s)`: a 16 m x 10 m open "
        "office, people walk (1.0-1.4 m/s mean per walk, gait sway) between desks, kitchen, doors and a printer, sit "
        "at desks (10-40 s), stand, leave through doors; the robot patrols the aisles (0.3-0.6 m/s, turning in place). "
        f"Seed {a.seeds[0]}: walk mean speed {st['walk_mean_speed_mps']['mean']:.2f} m/s, posture shares "
        + ", ".join(f"{k} {v:.2f}" for k, v in st["posture_share"].items())
        + f", {st['mean_people_within_8m_of_robot']:.1f} people within 8 m of the robot on average.",
        "- Detectors (`hriml.sensing.people_detectors`, parameters and sources in their docstrings): `leg_detector` "
        "(270 deg, 0.1-8 m, 12.5 Hz, 0.09 m noise, p=0.85, sitting people seen, laser occlusion, flickering "
        "chair/table-leg clutter and 0.2 random false positives per scan) and `upper_body_detector` (58 deg, "
        "0.5-5 m, 25 Hz with 10 % dropped frames, 0.05 m noise, p=0.9, sitting people never seen, 0.02 false "
        "positives per frame). One set of detections per seed, shared by all detector sets.",
        "- Tracker: `PeopleTracker` with `conf/people_tracker/default.yaml` (UKF, CV noise and the detectors' "
        "Cartesian noise from the file); `legs` and `upper_body` keep the file's matching algorithm, `both_NN` and "
        "`both_NNJPDA` override it for both detectors.",
        f"- Scoring (`hriml.perception.people_tracking_eval`): `motmetrics` `MOTAccumulator` at {a.score_hz:g} Hz, "
        "the tracker predicted to each scoring time, "
        f"Euclidean floor distance gated at {a.gate:g} m; ground truth = people present within the laser's "
        "270 deg x 8 m around the robot (occluded people included); tracks matched to people outside it are ignored. "
        "MOTP is the mean distance of matched pairs (m). `updates_per_s` = detector messages per second of "
        "`add_detections` CPU time on this machine (2-core Intel Xeon, one thread).", "",
        "## Results", "", table, "",
        "Per-seed rows: `table_per_seed.csv`. Figure: `figures/office_scene.png` (ground truth grey, robot dashed, "
        "detections as dots, tracks coloured).", "",
        f"Trajectories (seed 003 §II-D): the tracks of that scene ({fig_set}, seed {a.seeds[0]}) stitched by "
        f"`hriml.perception.trajectory_stitching.TrajectoryStitcher` (chunks of 20 poses, a track finished after 2 s "
        f"without an update), published in {n_chunks} chunks and reassembled into {n_traj} trajectories "
        f"(mean length {mean_len:.1f} m): `trajectories.csv` (track id, UUID, t, x, y).", "",
        "## Reading", "", *_reading(summ), "",
    ]
    atomic_write_text(out / "README.md", "\n".join(readme))
    print(table)
    print(f"wrote {out} ({total:.1f} s)")
