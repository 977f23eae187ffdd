"""Hostile-input probes (issue 13): every bad input tried, what it gets, under a memory limit.

    python experiments/reliability/probe.py                 # all cases, about 4 min on 2 cores
    python experiments/reliability/probe.py --only csv      # the cases whose id contains "csv"

Each case runs in its own Python process with an address-space limit (``--mem-gb``, default 4) and a time
limit (``--timeout``, default 240 s), in a scratch folder prepared once (a 4-step forecaster checkpoint,
its ONNX export, an action-classifier ONNX, small CSV and BVH files). A case states what a careful tool
does with the input:

- ``error``: one clear message (a ``ValueError`` raised, or a command's non-zero exit with its message: hriml's
  ``<prog>: error:`` line, Hydra's own for a bad override) matching a pattern that names the input and what
  was expected, and no traceback;
- ``ok``: a correct result, checked by the case itself (it prints ``OK ...``).

The verdict is ``pass`` when the outcome is the stated one and ``DEFECT`` otherwise (a traceback, a wrong
message, a silent result, the memory or time limit). Writes ``probes.csv`` and ``probes.md`` next to this
file. Nothing here reads ``../shared``.
"""

from __future__ import annotations

import argparse
import os
import re
import resource
import subprocess
import sys
import tempfile
import textwrap
import time
from dataclasses import dataclass
from pathlib import Path

import pandas as pd

HERE = Path(__file__).resolve().parent
ROOT = HERE.parents[1]
BVH = ROOT / "tests" / "data" / "cmu_01_01.bvh"


@dataclass
class Case:
    id: str
    group: str
    what: str
    code: str           # Python run in the scratch folder; may use W (the scratch Path) and the helpers below
    expect: str         # "error" or "ok"
    pattern: str        # regex the message (error) or the printed OK line (ok) must match


PRELUDE = textwrap.dedent('''
    import os, sys, json, math
    from pathlib import Path
    import numpy as np
    W = Path(os.environ["PROBE_WORK"])

    def cli(module, *args):
        """Run a console entry point in this process, as the user's shell would."""
        import importlib
        sys.argv = [module, *args]
        importlib.import_module(module).main()

    def body(n):
        from hriml.skeleton import UPPER8
        base = {"neck": (0, 0, 1.5), "head": (0, 0, 1.7), "r_shoulder": (-0.2, 0, 1.45), "r_elbow": (-0.22, 0, 1.15),
                "r_wrist": (-0.22, 0.05, 0.9), "l_shoulder": (0.2, 0, 1.45), "l_elbow": (0.22, 0, 1.15),
                "l_wrist": (0.22, 0.05, 0.9)}
        b = np.array([base[j] for j in UPPER8.joints], dtype=float)
        return b[None] + 0.05 * np.sin(np.arange(n) / 7.0)[:, None, None] * np.array([1.0, 0.5, 0.0])

    def write_csv(name, t, poses):
        from hriml.skeleton import UPPER8
        cols = [f"{j}_{a}" for j in UPPER8.joints for a in "xyz"]
        rows = [",".join(["timestamp"] + cols)]
        rows += [",".join([repr(float(ti))] + [repr(float(v)) for v in p.reshape(-1)]) for ti, p in zip(t, poses)]
        (W / name).write_text("\\n".join(rows) + "\\n")
        return W / name
''')

SETUP = textwrap.dedent('''
    import shutil, subprocess
    run = W / "run"
    subprocess.run([sys.executable, "-m", "hriml.apps.train", "experiment=smoke", "logger=none", "trainer.max_steps=4",
                    "trainer.val_check_interval=2", "evaluate.figures=false", f"hydra.run.dir={run}"],
                   check=True, capture_output=True, cwd=W)
    subprocess.run([sys.executable, "-m", "hriml.apps.export", f"ckpt={run}/checkpoints/best.ckpt", "mlflow=false",
                    f"out={W}/model.onnx", f"hydra.run.dir={W}/export_run"], check=True, capture_output=True, cwd=W)
    from hriml.models.action import ActionClassifier
    from hriml.runtime.export_action import export_action
    export_action(ActionClassifier(hidden=(8, 8, 8, 8)), W / "action_classifier.onnx", batch_sizes=(1,))
    print("OK setup")
''')


def _c(id, group, what, code, expect, pattern) -> Case:
    return Case(id, group, what, textwrap.dedent(code), expect, pattern)


CKPT = 'W / "run" / "checkpoints" / "best.ckpt"'

CASES = [
    # --- silent wrong results ---------------------------------------------------------------------------
    _c("train_lr_1e30", "diverged run", "hriml-train optim.lr=1e30 (the model diverges)", '''
        cli("hriml.apps.train", "experiment=smoke", "logger=none", "trainer.max_steps=20", "trainer.val_check_interval=10",
            "optim.lr=1e30", f"hydra.run.dir={W}/diverged")''', "error", r"training diverged at step \d+"),
    _c("eval_nan_weights", "diverged run", "hriml-evaluate on a checkpoint whose weights are NaN", f'''
        import torch
        ck = torch.load({CKPT}, weights_only=True)
        ck["state_dict"] = {{k: v * float("nan") if v.is_floating_point() else v for k, v in ck["state_dict"].items()}}
        torch.save(ck, W / "nan.ckpt")
        cli("hriml.apps.evaluate", f"ckpt={{W}}/nan.ckpt", "data.synthetic.n_subjects=3", "data.synthetic.duration_s=10",
            "data.synthetic.val_subjects=[S02]", "data.synthetic.test_subjects=[S03]", f"out_dir={{W}}/nan_eval", "figures=false")''',
       "error", r"NaN or infinite"),
    _c("predict_nan_weights_onnx", "diverged run", "Predictor.predict of an ONNX model that outputs NaN", f'''
        import onnx
        from onnx import numpy_helper
        m = onnx.load(W / "model.onnx")
        for init in m.graph.initializer:
            a = numpy_helper.to_array(init)
            if a.dtype == np.float32 and a.size > 100:
                init.CopyFrom(numpy_helper.from_array(np.full_like(a, np.nan), init.name))
        onnx.save(m, W / "nan.onnx")
        from hriml.runtime import load_predictor
        p = load_predictor(W / "nan.onnx")
        p.predict(np.zeros((p.t_in, 17, 3), np.float32) + body(1)[0, :1])''', "error", r"non-finite|NaN"),
    _c("csv_ms_timestamps", "units", "CSV with timestamps in milliseconds", '''
        from hriml.data.csv_loader import load_csv
        load_csv(write_csv("ms.csv", np.arange(60) * 1000 / 15, body(60)))''', "error", r"time_units='ms'"),
    _c("csv_ms_timestamps_declared", "units", "the same file with time_units='ms'", '''
        from hriml.data.csv_loader import load_csv
        s = load_csv(write_csv("ms.csv", np.arange(60) * 1000 / 15, body(60)), time_units="ms")
        assert s.fps == 15.0 and len(s) == 60
        print("OK 15 FPS, 60 frames")''', "ok", r"OK 15 FPS"),
    _c("csv_mm_coordinates", "units", "CSV with coordinates in millimetres", '''
        from hriml.data.csv_loader import load_csv
        load_csv(write_csv("mm.csv", np.arange(60) / 15, body(60) * 1000))''', "error", r"units='mm'"),
    _c("bvh_nan_values", "units", "BVH whose motion block holds nan and inf", f'''
        import logging
        logging.basicConfig(level=logging.WARNING, format="%(message)s", stream=sys.stdout)
        lines = Path("{BVH}").read_text().splitlines()
        i = next(k for k, l in enumerate(lines) if l.startswith("Frame Time")) + 1
        for k in (i + 3, i + 4):
            v = lines[k].split(); v[3] = "nan"; v[5] = "inf"; lines[k] = " ".join(v)
        (W / "nan.bvh").write_text("\\n".join(lines) + "\\n")
        from hriml.data.bvh import load_bvh
        s = load_bvh(W / "nan.bvh", joint_map="cmu")
        print("OK", s.meta.get("non_finite_frames"), "frames reported")''', "ok", r"2 of \d+ frames hold nan/inf.*OK 2 frames"),
    _c("ckpt_negative_fps", "units", "checkpoint whose hyper-parameter fps is -15", f'''
        import torch
        ck = torch.load({CKPT}, weights_only=True); ck["hyper_parameters"]["fps"] = -15.0
        torch.save(ck, W / "fps.ckpt")
        from hriml.training.checkpoint import load_forecast_module
        load_forecast_module(W / "fps.ckpt")''', "error", r"fps.ckpt: bad hyper_parameters: fps must be a finite number > 0"),
    _c("online_t_1e18", "units", "OnlinePredictor fed timestamps near 1e18 s", '''
        from hriml.runtime import load_predictor
        from hriml.runtime.online import OnlinePredictor
        o = OnlinePredictor(load_predictor(W / "model.onnx"))
        for k in range(40):
            o.push(1e18 + k / 15, np.zeros((17, 3)) + 1.0)''',
       "error", r"too large to resolve frames"),
    # --- work lost -------------------------------------------------------------------------------------
    _c("sigterm_saves_last", "work lost", "hriml-train killed with SIGTERM 15 s in, default cadence", '''
        import signal, subprocess, time, torch
        run = W / "killed"
        p = subprocess.Popen([sys.executable, "-m", "hriml.apps.train", "experiment=smoke", "logger=none",
                              "trainer.max_steps=100000", f"hydra.run.dir={run}"], cwd=W,
                             stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        while not (run / "config.yaml").exists():
            time.sleep(0.2)
        time.sleep(15); p.send_signal(signal.SIGTERM); rc = p.wait(120)
        step = torch.load(run / "checkpoints" / "last.ckpt", weights_only=True)["global_step"]
        assert rc == 143 and step > 0, (rc, step)
        print(f"OK exit {rc}, last.ckpt at step {step}")''', "ok", r"OK exit 143, last.ckpt at step [1-9]"),
    # --- machine-wide failures -------------------------------------------------------------------------
    _c("csv_jump_1e6_s", "memory", "CSV whose one timestamp jumps by +1e6 s", '''
        from hriml.data.csv_loader import load_csv_segments
        t = np.arange(120) / 15; t[60:] += 1e6
        segs = load_csv_segments(write_csv("jump.csv", t, body(120)))
        print("OK", len(segs), "segments of", [len(s) for s in segs], "frames")''', "ok", r"OK 2 segments of \[60, 60\]"),
    _c("csv_jump_1e6_s_load_csv", "memory", "the same file through load_csv", '''
        from hriml.data.csv_loader import load_csv
        t = np.arange(120) / 15; t[60:] += 1e6
        load_csv(write_csv("jump.csv", t, body(120)))''', "error", r"gap"),
    _c("tracker_10k_clutter", "memory", "people tracker: 10,000 detections on 3 consecutive frames", '''
        from hriml.perception.people_tracker import PeopleTracker
        from hriml.perception.people_tracker_config import DetectorConfig, TrackerConfig
        tr = PeopleTracker(TrackerConfig(detectors={"leg_detector": DetectorConfig(name="leg_detector",
                                                                                  noise_xy=(0.2, 0.2), matching_algorithm="NNJPDA")}))
        det = next(iter(tr.config.detectors))
        rng = np.random.default_rng(0)
        for k in range(3):
            tr.add_detections(det, 0.1 * k, rng.uniform(-50, 50, size=(10000, 2)))
        print("OK 3 frames,", tr.stats["chains_dropped"], "chains dropped")''', "ok", r"OK 3 frames"),
    _c("online_rate_1e9", "memory", "OnlinePredictor(max_rate_hz=1e9)", '''
        from hriml.runtime import load_predictor
        from hriml.runtime.online import OnlinePredictor
        OnlinePredictor(load_predictor(W / "model.onnx"), max_rate_hz=1e9)''', "error", r"max_rate_hz"),
    _c("online_gap_1e9", "memory", "OnlinePredictor(max_gap_s=1e9)", '''
        from hriml.runtime import load_predictor
        from hriml.runtime.online import OnlinePredictor
        OnlinePredictor(load_predictor(W / "model.onnx"), max_gap_s=1e9)''', "error", r"max_gap_s"),
    _c("bvh_lying_frame_count", "memory", "BVH header with Frames: 1000000000 over 3 lines", f'''
        lines = Path("{BVH}").read_text().splitlines()
        i = next(k for k, l in enumerate(lines) if l.startswith("Frames:"))
        lines[i] = "Frames: 1000000000"
        (W / "lying.bvh").write_text("\\n".join(lines[: i + 5]) + "\\n")
        from hriml.data.bvh import load_bvh
        load_bvh(W / "lying.bvh", joint_map="cmu")''', "error", r"lying.bvh"),
    # --- trust -----------------------------------------------------------------------------------------
    _c("ckpt_target_os_system", "trust", "checkpoint whose net._target_ is os.system", f'''
        import torch
        ck = torch.load({CKPT}, weights_only=True)
        ck["hyper_parameters"]["net"] = {{"_target_": "os.system", "command": f"touch {{W}}/pwned"}}
        torch.save(ck, W / "evil.ckpt")
        from hriml.runtime import load_predictor
        try:
            load_predictor(W / "evil.ckpt")
        finally:
            assert not (W / "pwned").exists(), "the checkpoint ran a command"''', "error", r"not a forecasting network"),
    _c("onnx_mode", "trust", "mode of an exported ONNX file under umask 022", '''
        import stat
        os.umask(0o022)
        from hriml.models.action import ActionClassifier
        from hriml.runtime.export_action import export_action
        export_action(ActionClassifier(hidden=(8, 8, 8, 8)), W / "mode.onnx", batch_sizes=(1,))
        print("OK", oct(stat.S_IMODE(os.stat(W / "mode.onnx").st_mode)), "and forecaster",
              oct(stat.S_IMODE(os.stat(W / "model.onnx").st_mode)))''', "ok", r"OK 0o644 and forecaster 0o644"),
    _c("ckpt_random_bytes", "trust", "a file of random bytes as ckpt", '''
        (W / "noise.ckpt").write_bytes(np.random.default_rng(1).bytes(4096))
        cli("hriml.apps.evaluate", f"ckpt={W}/noise.ckpt")''', "error", r"not a readable PyTorch checkpoint"),
    # --- clear errors ----------------------------------------------------------------------------------
    _c("evaluate_no_ckpt", "clear errors", "hriml-evaluate without ckpt", '''
        cli("hriml.apps.evaluate")''', "error", r"ckpt is required"),
    _c("export_no_ckpt", "clear errors", "hriml-export without ckpt", '''
        cli("hriml.apps.export")''', "error", r"ckpt is required"),
    _c("bvh_no_paths", "clear errors", "hriml-evaluate data=bvh without data.paths", '''
        cli("hriml.apps.evaluate", "ckpt=x.ckpt", "data=bvh")''', "error", r"data.paths is required"),
    _c("seed_abc", "clear errors", "hriml-train seed=abc", '''
        cli("hriml.apps.train", "seed=abc")''', "error", r"seed='abc': expected a whole number"),
    _c("max_steps_abc", "clear errors", "hriml-train trainer.max_steps=abc", '''
        cli("hriml.apps.train", "trainer.max_steps=abc")''', "error", r"trainer.max_steps='abc'"),
    _c("unknown_key", "clear errors", "hriml-train trainer.max_stepz=5 (a typo)", '''
        cli("hriml.apps.train", "trainer.max_stepz=5")''', "error", r"max_stepz"),
    _c("qtc_threshold_abc", "clear errors", "qtc_states(..., quantisation_threshold='abc')", '''
        from hriml.qsr.qtc import qtc_states
        k = np.c_[np.linspace(0, 2, 10), np.zeros(10)]; l = k[::-1] + [0, 1]
        qtc_states(k, l, quantisation_threshold="abc")''', "error", r"quantisation_threshold"),
    _c("action_onnx_as_forecaster", "clear errors", "an action-classifier ONNX given to load_predictor", '''
        from hriml.runtime import load_predictor
        load_predictor(W / "action_classifier.onnx")''', "error", r"action classifier"),
    _c("predict_wrong_joints", "clear errors", "Predictor.predict with 8 joints for a 17-joint model", '''
        from hriml.runtime import load_predictor
        p = load_predictor(W / "model.onnx")
        p.predict(np.zeros((p.t_in, 8, 3), np.float32))''', "error", r"17"),
    _c("csv_non_numeric", "clear errors", "CSV with a non-numeric cell", '''
        from hriml.data.csv_loader import load_csv
        path = write_csv("text.csv", np.arange(30) / 15, body(30))
        rows = path.read_text().splitlines(); rows[5] = rows[5].replace(rows[5].split(",")[3], "abc", 1)
        path.write_text("\\n".join(rows) + "\\n")
        load_csv(path)''', "error", r"text.csv: column .* is not a number"),
    _c("csv_empty", "clear errors", "an empty CSV file", '''
        from hriml.data.csv_loader import load_csv
        (W / "empty.csv").write_text("")
        load_csv(W / "empty.csv")''', "error", r"empty.csv: empty file"),
    _c("tracker_nan_detection", "clear errors", "people tracker given a NaN detection", '''
        from hriml.perception.people_tracker import PeopleTracker
        from hriml.perception.people_tracker_config import DetectorConfig, TrackerConfig
        tr = PeopleTracker(TrackerConfig(detectors={"leg_detector": DetectorConfig(name="leg_detector",
                                                                                  noise_xy=(0.2, 0.2), matching_algorithm="NNJPDA")}))
        tr.add_detections(next(iter(tr.config.detectors)), 0.0, np.array([[1.0, float("nan")]]))''',
       "error", r"add_detections\(.leg_detector., t=0\): positions: detection 0 is NaN or inf"),
]


def _limit(mem_gb: float):
    def set_limits():
        lim = int(mem_gb * 2**30)
        resource.setrlimit(resource.RLIMIT_AS, (lim, lim))
    return set_limits


RUNNER = textwrap.dedent('''
    import resource, sys, traceback
    code = open(sys.argv[1]).read()
    try:
        exec(compile(code, "<probe>", "exec"), {"__name__": "__probe__"})
        status = "returned"
    except SystemExit as e:
        status = f"exit {e.code}"
    except BaseException as e:  # the probe reports what escaped
        print(f"RAISED {type(e).__name__}: {str(e).splitlines()[0] if str(e) else ''}")
        traceback.print_exc()
        status = "raised"
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(f"PROBE status={status} peak_mb={peak:.0f}")
''')


def run_case(case: Case, work: Path, mem_gb: float, timeout: float) -> dict:
    src = work / f"case_{case.id}.py"
    src.write_text(PRELUDE + "\n" + case.code)
    runner = work / "runner.py"
    runner.write_text(RUNNER)
    env = dict(os.environ, PROBE_WORK=str(work), MLFLOW_TRACKING_URI=f"sqlite:///{work / 'mlflow.db'}",
               HYDRA_FULL_ERROR="0", OMP_NUM_THREADS="1")
    env.pop("HRIML_DEBUG", None)
    t0 = time.perf_counter()
    try:
        p = subprocess.run([sys.executable, str(runner), str(src)], cwd=work, env=env, capture_output=True, text=True,
                           timeout=timeout, preexec_fn=_limit(mem_gb))
        out, rc = p.stdout + p.stderr, p.returncode
    except subprocess.TimeoutExpired as e:
        out, rc = f"{e.stdout or ''}{e.stderr or ''}\nTIMEOUT after {timeout:.0f} s", None
    seconds = time.perf_counter() - t0
    return _verdict(case, out.replace(str(work), "<scratch>"), rc, seconds)


def _message(out: str) -> str:
    for pat in (r"^\S+: error: (.*)$", r"^(Could not override .*|Key '.*' not in .*)$", r"^RAISED (?:\w*Error|\w+): (.*)$", r"^(OK .*)$"):
        m = re.search(pat, out, re.M)
        if m:
            return m.group(1).strip()
    lines = [l for l in out.splitlines() if l.strip() and not l.startswith("PROBE")]
    return lines[-1].strip() if lines else ""


def _verdict(case: Case, out: str, rc, seconds: float) -> dict:
    m = re.search(r"PROBE status=(\S+(?: \S+)?) peak_mb=(\d+)", out)
    status, peak = (m.group(1), int(m.group(2))) if m else ("killed" if rc is not None else "timeout", None)
    traceback = "Traceback (most recent call last)" in out and "RAISED" not in out
    raised = re.search(r"^RAISED (\w+)", out, re.M)
    if case.expect == "error":
        clear_cli = status.startswith("exit") and status not in ("exit 0", "exit None")  # a message, no traceback
        clear_raise = raised and raised.group(1) in ("ValueError", "FileNotFoundError", "NonFiniteError",
                                                     "NonFiniteOutputError", "KeyError", "GapError", "StreamError")
        outcome = "clear error" if (clear_cli or clear_raise) and not traceback else (
            f"{raised.group(1)}" if raised else status)
        ok = outcome == "clear error" and re.search(case.pattern, out, re.M | re.S) is not None
    else:
        outcome = "handled" if status == "returned" and "OK" in out else (raised.group(1) if raised else status)
        ok = outcome == "handled" and re.search(case.pattern, out, re.M | re.S) is not None
    return {"id": case.id, "group": case.group, "input": case.what, "expected": case.expect,
            "outcome": outcome, "verdict": "pass" if ok else "DEFECT", "message": _message(out)[:160],
            "peak_mb": peak, "seconds": round(seconds, 1)}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--only", default="", help="run the cases whose id contains this text")
    ap.add_argument("--mem-gb", type=float, default=4.0)
    ap.add_argument("--timeout", type=float, default=240.0)
    ap.add_argument("--out", type=Path, default=HERE)
    args = ap.parse_args(argv)
    cases = [c for c in CASES if args.only in c.id]
    with tempfile.TemporaryDirectory(prefix="hriml-probe-") as tmp:
        work = Path(tmp)
        setup = run_case(Case("setup", "-", "setup", SETUP, "ok", r"OK setup"), work, 8.0, 600)
        if setup["verdict"] != "pass":
            print(f"setup failed: {setup['message']}", file=sys.stderr)
            return 1
        rows = []
        for i, case in enumerate(cases, 1):
            row = run_case(case, work, args.mem_gb, args.timeout)
            rows.append(row)
            print(f"[{i}/{len(cases)}] {row['verdict']:6s} {case.id}: {row['outcome']} ({row['seconds']} s) "
                  f"{row['message'][:90]}", flush=True)
    df = pd.DataFrame(rows, columns=["id", "group", "input", "expected", "outcome", "verdict", "message", "peak_mb",
                                     "seconds"])
    if not args.only:
        _write(df, args.out)
    n_bad = int((df["verdict"] != "pass").sum())
    print(f"{len(df) - n_bad} passed, {n_bad} failed")
    return 1 if n_bad else 0


def _write(df: pd.DataFrame, out: Path) -> None:
    from hriml.files import atomic_write_text

    atomic_write_text(out / "probes.csv", df.to_csv(index=False))
    counts = df.groupby(["expected", "verdict"]).size().to_dict()
    md = ["# Hostile-input probes", "",
          "Regenerate: `python experiments/reliability/probe.py` (each case in its own process, "
          f"{df['seconds'].sum():.0f} s in all on the machine that wrote this).", "",
          f"{len(df)} cases; " + ", ".join(f"{n} {v} ({e})" for (e, v), n in sorted(counts.items())) + ".", "",
          df.drop(columns=["id"]).to_markdown(index=False), ""]
    atomic_write_text(out / "probes.md", "\n".join(md))


if __name__ == "__main__":
    sys.exit(main())
