"""Speed of hriml.perception.people_tracker: tracker updates per second (one update = one detector message).

10 people walk at constant velocity (0.3-1.2 m/s) in a 20 m x 20 m area; two asynchronous detectors,
leg_detector (0.2 m noise, 10 Hz) and upper_body_detector (0.5 m noise, 25 Hz), each message holding one
detection per person (~10). The messages are generated first; only ``add_detections`` is timed, after a 2 s
warm-up so that all 10 tracks exist. Usage::

    OMP_NUM_THREADS=1 python experiments/people_tracker_speed/bench.py [--seconds 60] [--repeats 3]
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


def bench(filter_type: str, alg: str, msgs, repeats: int, clutter_density: float = 0.2) -> dict:
    cfg = TrackerConfig(filter_type=filter_type, clutter_density=clutter_density, detectors={
        "leg_detector": DetectorConfig("leg_detector", (0.2, 0.2), alg),
        "upper_body_detector": DetectorConfig("upper_body_detector", (0.5, 0.5), alg),
    })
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


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seconds", type=float, default=60.0)
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    msgs = make_messages(args.seconds)
    rows = [bench(f, a, msgs, args.repeats) for f in ("UKF", "EKF") for a in ("NN", "NNJPDA")]
    rows += [bench(f, "NNJPDA", msgs, args.repeats, clutter_density=0.02) for f in ("UKF", "EKF")]
    with open(HERE / "speed.csv", "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    cpu = platform.machine()
    try:
        names = [ln.split(":", 1)[1].strip() for ln in open("/proc/cpuinfo") if ln.startswith("model name")]
        cpu = f"{names[0]}, {len(names)} cores"
    except (OSError, IndexError):
        pass
    lines = [
        "# People tracker speed (10 people, 2 detectors: leg 10 Hz + upper body 25 Hz)",
        "",
        f"Best of {args.repeats} runs over {rows[0]['updates']} messages (~10 detections each), one process, "
        f"`OMP_NUM_THREADS=1`, numpy {np.__version__}, Python {platform.python_version()}, {cpu}.",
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
    print("\n".join(lines))


if __name__ == "__main__":
    main()
