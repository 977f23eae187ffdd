"""``hriml-bench pose3d``: per-frame time of the multi-person perception stages, by number of people.

For 1-4 people in rendered synthetic scenes (455 x 256, :mod:`hriml.data.scenes`): the CNN through ONNX
Runtime (the exported :class:`~hriml.models.pose3d.Pose3DNet`; its time does not depend on its weights, so
without ``--model`` an untrained network of the deployed size is timed), the priority-redundancy association
on the scene's ground-truth-encoded maps and, with ``--model <pose3d.onnx>`` (from ``hriml-export``), also on
that trained network's own maps, and the skeleton tracker on the people's 3D poses. Targets (issue 6): CNN <= 30 ms
on 2 cores and flat in the number of people, association <= 2 ms and tracker <= 0.5 ms for 4 people.
"""

from __future__ import annotations

import argparse
import os
import platform
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import onnxruntime as ort
import pandas as pd
import torch

from hriml.data.pose3d_targets import encode_targets
from hriml.data.scenes import make_scene_sequence, render
from hriml.machine import cpu_model
from hriml.models.pose3d import Pose3DNet, limbs_of
from hriml.perception.pose3d_inference import associate
from hriml.perception.skeleton_tracker import SkeletonTracker
from hriml.runtime.export_pose3d import export_pose3d
from hriml.tables import write_table

__all__ = ["bench_pose3d", "main"]


def _median_ms(fn, n: int, warmup: int = 3) -> float:
    for _ in range(warmup):
        fn()
    ts = []
    for _ in range(n):
        t0 = time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t0)
    return 1e3 * float(np.median(ts))


def bench_pose3d(people=(1, 2, 3, 4), calls: int = 30, threads: int = 2, seed: int = 0,
                 model: str | Path | None = None) -> pd.DataFrame:
    """One row per number of people: the median ms of the CNN (ORT), the association and the tracker."""
    torch.manual_seed(seed)
    if model is not None and not Path(model).is_file():
        raise FileNotFoundError(f"--model {model}: no such ONNX file (export one with hriml-export)")
    with tempfile.TemporaryDirectory() as d:
        path = Path(model) if model is not None else Path(d) / "pose3d.onnx"
        if model is None:
            export_pose3d(Pose3DNet(in_channels=2).eval(), path)
        so = ort.SessionOptions()
        so.intra_op_num_threads = threads
        sess = ort.InferenceSession(str(path), so, providers=["CPUExecutionProvider"])
        rows = [_row(n, sess, calls, seed, trained=model is not None) for n in people]
    return pd.DataFrame(rows)


def _row(n: int, sess, calls: int, seed: int, trained: bool) -> dict:
    """The timings for one scene of ``n`` people: the CNN (``sess``), the association on the scene's ideal maps
    (and, for a ``trained`` network, on its own maps), the tracker and the renderer."""
    sc = make_scene_sequence(n, 2.0, fps=10, seed=seed + n)
    r = render(sc, 0)
    W, H = sc.camera.image_size
    image = np.stack([r["depth"], r["thermal"]])[None].astype(np.float32)
    t = encode_targets(r["joints_2d"], r["joints_3d"], r["visible"], limbs_of(), Pose3DNet.map_size(H, W))
    K = sc.camera.intrinsics.K
    found = associate(t["heatmaps"], t["pafs"], t["locmaps"], K)
    tracker = SkeletonTracker()
    frames = [render(sc, k)["joints_3d"] for k in range(5)]
    k = [0]

    def track():
        tracker.update(frames[k[0] % len(frames)])
        k[0] += 1

    row = {
        "people": n, "people_found": len(found), "image": f"{W}x{H}",
        "cnn_ort_ms": _median_ms(lambda: sess.run(None, {"image": image}), calls),
        "association_ms": _median_ms(lambda: associate(t["heatmaps"], t["pafs"], t["locmaps"], K), calls),
    }  # fmt: skip
    if trained:  # the trained network's own maps
        hm, pf, lm = (a[0] for a in sess.run(None, {"image": image}))
        row["people_found_cnn"] = len(associate(hm, pf, lm, K))
        row["association_cnn_ms"] = _median_ms(lambda: associate(hm, pf, lm, K), calls)
    return {
        **row,
        "tracker_ms": _median_ms(track, max(calls, 100)),
        "render_ms": _median_ms(lambda: render(sc, 0), 5, warmup=1),
    }  # fmt: skip


def main(argv=None) -> int:
    """``hriml-bench pose3d``: run :func:`bench_pose3d`, write ``pose3d_runtime.{csv,md}`` and print it."""
    ap = argparse.ArgumentParser(prog="hriml-bench pose3d", description=__doc__.split("\n\n")[0])
    ap.add_argument("--calls", type=int, default=30)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--model", type=Path, default=None,
                    help="a trained pose3d.onnx (hriml-export): also time the association on its maps")
    ap.add_argument("--out", type=Path, default=Path("experiments/pose3d_runtime"))
    a = ap.parse_args(argv)
    if a.calls < 1 or a.threads < 1:
        ap.error("--calls and --threads must be >= 1")
    if a.model is not None and not a.model.is_file():
        ap.error(f"--model {a.model}: no such file (export the CNN with hriml-export ckpt=<best.ckpt>)")
    df = bench_pose3d(calls=a.calls, threads=a.threads, model=a.model)
    write_table(df, a.out, "pose3d_runtime", "Multi-person perception: per-frame time of each stage (ms, median)",
                [f"machine: {cpu_model()}, {os.cpu_count()} logical CPUs, Python {platform.python_version()}, "
                 f"onnxruntime {ort.__version__}; ORT intra-op threads = {a.threads}",
                 ("cnn_ort_ms: the exported Pose3DNet " + (f"{a.model}" if a.model else "(untrained weights: the "
                  "time does not depend on them)") + " on a 2-channel (depth, thermal) 455x256 frame; "
                  "association_ms: Algorithm 1 on the frame's ground-truth-encoded maps"
                  + ("; association_cnn_ms / people_found_cnn: on the trained network's maps" if a.model else "")
                  + "; tracker_ms: one SkeletonTracker.update"),
                 "targets (issue 6): CNN <= 30 ms flat in people; association <= 2 ms and tracker <= 0.5 ms for 4",
                 "command: hriml-bench pose3d " + " ".join(sys.argv[2:] if argv is None else argv)])
    print((a.out / "pose3d_runtime.md").read_text())
    return 0
