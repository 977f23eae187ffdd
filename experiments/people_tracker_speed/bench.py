"""Speed of hriml.perception.people_tracker: tracker updates per second (one update = one detector message).

10 people walk at constant velocity (0.3-1.2 m/s) in a 20 m x 20 m area; two asynchronous detectors,
leg_detector (0.2 m noise, 10 Hz) and upper_body_detector (0.5 m noise, 25 Hz), each message holding one
detection per person (~10). The messages are generated first; only ``add_detections`` is timed, after a 2 s
warm-up so that all 10 tracks exist.

Clutter case (``--clutter N``, default 3000; 0 skips it): the same people and detectors, each message
holding the ~10 people's detections plus ``N - 10`` uniform clutter detections over the 20 m x 20 m area;
every ``add_detections`` after a 2 s warm-up is timed on its own (best of ``--clutter-repeats`` runs) and
the ms/frame are reported next to the target (< 50 ms per message of 3,000 detections). Usage::

    OMP_NUM_THREADS=1 python experiments/people_tracker_speed/bench.py [--seconds 60] [--repeats 3]
        [--clutter 3000] [--clutter-seconds 5] [--clutter-repeats 3] [--only-clutter]
"""

from __future__ import annotations

import argparse
import csv
import platform
import time
from pathlib import Path

import numpy as np

from hriml.perception.people_tracker import DetectorConfig, PeopleTracker, TrackerConfig

HERE = Path(__file__).resolve().parent
CLUTTER_TARGET_MS = 50.0
"""Target: one message of 3,000 detections in under 50 ms (issue 13, item 7)."""


def make_messages(seconds: float, seed: int = 0):
    rng = np.random.default_rng(seed)
    p0 = rng.uniform(-10, 10, (10, 2))
    heading = rng.uniform(-np.pi, np.pi, 10)
    speed = rng.uniform(0.3, 1.2, 10)
    v = np.stack([np.cos(heading), np.sin(heading)], axis=1) * speed[:, None]
    msgs = [(0.1 * k, "leg_detector", 0.2) for k in range(int(seconds / 0.1))]
    msgs += [(0.04 * k, "upper_body_detector", 0.5) for k in range(int(seconds / 0.04))]
    msgs.sort(key=lambda m: (m[0], m[1]))
    return [(det, t, p0 + v * t + rng.normal(0, s, p0.shape)) for t, det, s in msgs]


def make_clutter_messages(seconds: float, n_detections: int, seed: int = 0):
    """:func:`make_messages`' people and detectors, each message padded with uniform clutter over the
    20 m x 20 m area to ``n_detections`` detections (people first, then clutter)."""
    rng = np.random.default_rng(seed + 1)
    out = []
    for det, t, z in make_messages(seconds, seed):
        clutter = rng.uniform(-10, 10, (max(n_detections - z.shape[0], 0), 2))
        out.append((det, t, np.concatenate([z, clutter])))
    return out


def tracker_config(filter_type: str, alg: str, clutter_density: float = 0.2) -> TrackerConfig:
    return TrackerConfig(filter_type=filter_type, clutter_density=clutter_density, detectors={
        "leg_detector": DetectorConfig("leg_detector", (0.2, 0.2), alg),
        "upper_body_detector": DetectorConfig("upper_body_detector", (0.5, 0.5), alg),
    })


def _clutter_run(filter_type: str, alg: str, msgs, warm_up: float):
    tr = PeopleTracker(tracker_config(filter_type, alg))
    ms, tracks, chains = [], [], []
    for det, t, z in msgs:
        t0 = time.perf_counter()
        tr.add_detections(det, t, z)
        dt = time.perf_counter() - t0
        if t >= warm_up:
            ms.append(1e3 * dt)
            tracks.append(len(tr))
            chains.append(tr.pending_chains)
    return tr, np.array(ms), tracks, chains


def bench_clutter(filter_type: str, alg: str, msgs, repeats: int = 3, warm_up: float = 2.0) -> dict:
    """Per-message wall time of ``add_detections`` after ``warm_up`` seconds of messages; of ``repeats``
    runs, the one with the lowest mean (other processes only ever add time)."""
    runs = [_clutter_run(filter_type, alg, msgs, warm_up) for _ in range(repeats)]
    tr, ms, tracks, chains = min(runs, key=lambda r: r[1].mean())
    return {
        "filter_type": filter_type,
        "matching_algorithm": alg,
        "detections_per_message": int(np.median([m[2].shape[0] for m in msgs])),
        "messages_timed": ms.size,
        "mean_ms": round(float(ms.mean()), 2),
        "median_ms": round(float(np.median(ms)), 2),
        "p95_ms": round(float(np.percentile(ms, 95)), 2),
        "max_ms": round(float(ms.max()), 2),
        "target_ms": CLUTTER_TARGET_MS,
        "under_target": bool(ms.mean() < CLUTTER_TARGET_MS),
        "mean_tracks": round(float(np.mean(tracks)), 1),
        "max_pending_chains": int(max(chains)),
        "chains_dropped": tr.stats["chains_dropped"],
        "jpda_fallbacks": tr.stats["jpda_fallbacks"],
    }


def bench(filter_type: str, alg: str, msgs, repeats: int, clutter_density: float = 0.2) -> dict:
    cfg = tracker_config(filter_type, alg, clutter_density)
    warm = [m for m in msgs if m[1] < 2.0]
    timed = [m for m in msgs if m[1] >= 2.0]
    best, tracks = np.inf, []
    for _ in range(repeats):
        tr = PeopleTracker(cfg)
        for m in warm:
            tr.add_detections(*m)
        t0 = time.perf_counter()
        for m in timed:
            tr.add_detections(*m)
            tracks.append(len(tr))
        best = min(best, time.perf_counter() - t0)
    return {
        "filter_type": filter_type,
        "matching_algorithm": alg,
        "clutter_density": clutter_density,
        "updates": len(timed),
        "seconds": round(best, 4),
        "updates_per_s": round(len(timed) / best, 1),
        "us_per_update": round(1e6 * best / len(timed), 1),
        "mean_tracks": round(float(np.mean(tracks)), 2),
        "tracks_created": tr.stats["tracks_created"],
        "jpda_fallbacks": tr.stats["jpda_fallbacks"],
    }


def _cpu() -> str:
    cpu = platform.machine()
    try:
        names = [ln.split(":", 1)[1].strip() for ln in open("/proc/cpuinfo") if ln.startswith("model name")]
        cpu = f"{names[0]}, {len(names)} cores"
    except (OSError, IndexError):
        pass
    return cpu


def _write_csv(path: Path, rows: list[dict]) -> None:
    with open(path, "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)


def run_speed(seconds: float, repeats: int) -> list[str]:
    msgs = make_messages(seconds)
    rows = [bench(f, a, msgs, repeats) for f in ("UKF", "EKF") for a in ("NN", "NNJPDA")]
    rows += [bench(f, "NNJPDA", msgs, repeats, clutter_density=0.02) for f in ("UKF", "EKF")]
    _write_csv(HERE / "speed.csv", rows)
    lines = [
        "# People tracker speed (10 people, 2 detectors: leg 10 Hz + upper body 25 Hz)",
        "",
        f"Best of {repeats} runs over {rows[0]['updates']} messages (~10 detections each), one process, "
        f"`OMP_NUM_THREADS=1`, numpy {np.__version__}, Python {platform.python_version()}, {_cpu()}.",
        "",
        "| filter | matching | clutter density (1/m^2) | updates/s | us/update | mean tracks | tracks created "
        "| JPDA fallbacks |",
        "|---|---|---:|---:|---:|---:|---:|---:|",
    ]
    for r in rows:
        lines.append(f"| {r['filter_type']} | {r['matching_algorithm']} | {r['clutter_density']} | "
                     f"{r['updates_per_s']:.0f} | {r['us_per_update']:.0f} | {r['mean_tracks']} | "
                     f"{r['tracks_created']} | {r['jpda_fallbacks']} |")
    (HERE / "speed.md").write_text("\n".join(lines) + "\n")
    return lines


def run_clutter(n_detections: int, seconds: float, repeats: int) -> list[str]:
    msgs = make_clutter_messages(seconds, n_detections)
    rows = [bench_clutter(f, a, msgs, repeats) for f in ("UKF", "EKF") for a in ("NN", "NNJPDA")]
    _write_csv(HERE / "clutter.csv", rows)
    lines = [
        f"# People tracker under clutter ({n_detections} detections per message: 10 people + uniform clutter "
        "over 20 m x 20 m)",
        "",
        f"Leg 10 Hz + upper body 25 Hz, {seconds:g} s of messages, each `add_detections` timed after a 2 s "
        f"warm-up ({rows[0]['messages_timed']} messages), the best (lowest mean) of {repeats} runs, "
        f"`OMP_NUM_THREADS=1`, numpy {np.__version__}, "
        f"Python {platform.python_version()}, {_cpu()}. Target: mean < {CLUTTER_TARGET_MS:g} ms per message.",
        "",
        "| filter | matching | detections/message | mean ms | median ms | p95 ms | max ms | target ms | under target "
        "| mean tracks | max pending chains | chains dropped | JPDA fallbacks |",
        "|---|---|---:|---:|---:|---:|---:|---:|---|---:|---:|---:|---:|",
    ]
    for r in rows:
        lines.append(f"| {r['filter_type']} | {r['matching_algorithm']} | {r['detections_per_message']} | "
                     f"{r['mean_ms']:.1f} | {r['median_ms']:.1f} | {r['p95_ms']:.1f} | {r['max_ms']:.1f} | "
                     f"{r['target_ms']:g} | {'yes' if r['under_target'] else 'no'} | {r['mean_tracks']} | "
                     f"{r['max_pending_chains']} | {r['chains_dropped']} | {r['jpda_fallbacks']} |")
    (HERE / "clutter.md").write_text("\n".join(lines) + "\n")
    return lines


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seconds", type=float, default=60.0)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--clutter", type=int, default=3000, help="detections per message of the clutter case (0: skip)")
    ap.add_argument("--clutter-seconds", type=float, default=5.0)
    ap.add_argument("--clutter-repeats", type=int, default=3)
    ap.add_argument("--only-clutter", action="store_true", help="skip the uncluttered speed table")
    args = ap.parse_args()
    if not args.only_clutter:
        print("\n".join(run_speed(args.seconds, args.repeats)))
    if args.clutter > 0:
        print("\n".join(run_clutter(args.clutter, args.clutter_seconds, args.clutter_repeats)))


if __name__ == "__main__":
    main()
