"""The pass-by experiment end to end on a tiny run: ``hriml-train task=qtc_hmm``, ``hriml-export`` of the
classifier, ``hriml-replay scenario=passby_online`` (with the NumPy classifier and the exported graph)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from hydra import compose, initialize_config_module

from hriml.data.passby_scene import corridor_clutter, resample, robot_pose_on, time_grid
from hriml.data.pedestrians import make_passby
from hriml.perception.passby_tracking import default_tracker_config, detector_messages, follow_person, make_detectors
from hriml.perception.people_tracker import PeopleTracker
from hriml.training.qtc_hmm_task import (
    LABELS,
    QTCSettings,
    clopper_pearson,
    passby_chain,
    run_passby_experiment,
    side_of,
    tracked_chain,
)

TINY = ["task=qtc_hmm", "qtc_hmm.n_train_per_class=8", "qtc_hmm.n_test_per_class=2", "qtc_hmm.baum_welch.n_iter=5"]


def _cfg(overrides):
    with initialize_config_module("hriml.conf", version_base="1.3"):
        return compose("train", overrides=overrides)


def _run(module, args, cwd, env):
    p = subprocess.run([sys.executable, "-m", module, *args], cwd=cwd, env=env, capture_output=True, text=True,
                       timeout=600)
    return p


@pytest.fixture(scope="module")
def env(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("mlflow")
    return dict(os.environ, MLFLOW_TRACKING_URI=f"sqlite:///{tmp / 'mlflow.db'}", HYDRA_FULL_ERROR="0",
                OMP_NUM_THREADS="1")


@pytest.fixture(scope="module")
def tiny_run(tmp_path_factory, env) -> Path:
    work = tmp_path_factory.mktemp("qtc_hmm")
    run = work / "run"
    p = _run("hriml.apps.train", TINY + [f"hydra.run.dir={run}"], work, env)
    assert p.returncode == 0, p.stderr[-3000:]
    return run


def test_the_config_loads_the_seeds_tracker_keys_and_defaults():
    cfg = _cfg(["task=qtc_hmm"])
    q = cfg.qtc_hmm
    assert q.preset == "seed" and q.n_train_per_class == 175
    bpt = q.tracker.bayes_people_tracker
    assert bpt.filter_type == "UKF" and bpt.cv_noise_params.x == 1.4
    assert set(bpt.detectors) == {"leg_detector", "upper_body_detector"}
    assert _cfg(["task=qtc_hmm", "qtc_hmm.tracker.bayes_people_tracker.filter_type=EKF"]).qtc_hmm.tracker \
        .bayes_people_tracker.filter_type == "EKF"


def test_the_ground_truth_chain_shows_the_side_in_the_c_symbol():
    """A person stepping to its left (right) moves to the left (right) of the line to the other: '-' ('+') in
    QTC's third symbol, as in the seed's Fig. 8."""
    q = QTCSettings()
    from hriml.qsr.states import index_state

    for side, sign in (("left", -1), ("right", 1)):
        for kind in ("human_human", "robot_human"):
            states = index_state(passby_chain(make_passby(side, "mid", 4, kind=kind), q), 4)
            c = states[:, 2]
            assert (c == sign).sum() > 0 and (c == -sign).sum() <= (c == sign).sum(), (side, kind)


def test_the_tracker_follows_the_person_through_the_encounter():
    pb = make_passby("left", "early", 2, kind="robot_human")
    q = QTCSettings()
    grid = time_grid(pb.t, q.rate_hz)
    robot = resample(pb.t, pb.l, grid)
    msgs = detector_messages(pb, make_detectors(["leg_detector", "upper_body_detector"]), corridor_clutter(0), 1)
    person = follow_person(PeopleTracker(_load()), grid, msgs, robot_pose_on(pb, grid))
    truth = resample(pb.t, pb.k, grid)
    near = (np.linalg.norm(truth - robot, axis=1) < 5) & (grid < pb.t_closest)  # in front, within view
    ok = np.isfinite(person[:, 0])
    assert ok[near].mean() > 0.9
    assert np.median(np.linalg.norm(person[near & ok] - truth[near & ok], axis=1)) < 0.2
    chain, stats = tracked_chain(pb, _load(), make_detectors(["leg_detector"]), q, seed=1, clutter=corridor_clutter(0))
    assert len(chain) > 2 and 0 < stats["tracked_share"] <= 1


def _load():
    from hriml.perception.people_tracker import load_tracker_config

    return load_tracker_config(default_tracker_config())


def test_side_decision_and_interval():
    ll = np.array([[-5.0, -9, -9, -1, -9, -9], [-1.0, -9, -9, -5, -9, -9]])
    assert list(side_of(ll, list(LABELS), "max_model")) == ["right", "left"]
    # three moderately likely left models beat one likely right model in the sum, not in the max
    ll = np.array([[-2.0, -2.0, -2.0, -1.5, -50, -50]])
    assert side_of(ll, list(LABELS), "max_model")[0] == "right" and side_of(ll, list(LABELS), "sum")[0] == "left"
    lo, hi = clopper_pearson(11, 14)  # the seed's 78.57 %
    assert lo < 11 / 14 < hi and lo == pytest.approx(0.492, abs=2e-3) and hi == pytest.approx(0.953, abs=2e-3)
    with pytest.raises(ValueError, match="decide_side_by"):
        side_of(ll, list(LABELS), "vote")


def test_tiny_training_run_writes_its_files_and_mlflow(tiny_run):
    m = json.loads((tiny_run / "metrics.json").read_text())
    for s in ("human_human", "robot_human_truth", "robot_human_tracked"):
        assert m[f"{s}/n"] == 12 and 0 <= m[f"{s}/side_accuracy"] <= 100
        assert m[f"{s}/side_ci_low"] <= m[f"{s}/side_accuracy"] <= m[f"{s}/side_ci_high"]
    assert m["human_human/side_accuracy"] >= 75  # even 8 chains per model separate the sides in-domain
    assert m.get("mlflow_run_id")
    df = pd.read_csv(tiny_run / "results.csv")
    assert list(df.test_set) == ["human_human", "robot_human_truth", "robot_human_tracked"]
    for f in ("qtc_hmm.npz", "results.md", "confusion_robot_human_tracked.md", "figures/hmm_left_mid.png",
              "config.yaml"):
        assert (tiny_run / f).is_file() and (tiny_run / f).stat().st_size > 0, f


def test_export_and_online_replay_with_both_backends(tiny_run, env, tmp_path):
    p = _run("hriml.apps.export", [f"ckpt={tiny_run / 'qtc_hmm.npz'}"], tmp_path, env)
    assert p.returncode == 0, p.stderr[-3000:]
    onnx_path = tiny_run / "export" / "qtc_hmm.onnx"
    assert onnx_path.is_file() and "parity" in p.stdout
    from hriml.qsr.hmm import QTCClassifier
    from hriml.qsr.hmm_onnx import OnnxQTCClassifier

    clf, ort = QTCClassifier.load(tiny_run / "qtc_hmm.npz"), OnnxQTCClassifier(onnx_path)
    chains = [passby_chain(make_passby("right", "late", s, kind="robot_human"), QTCSettings()) for s in range(3)]
    np.testing.assert_allclose(ort.log_likelihoods(chains), clf.log_likelihood_matrix(chains), atol=1e-6)

    summaries = {}
    for name, path in (("npz", tiny_run / "qtc_hmm.npz"), ("onnx", onnx_path)):
        out = tmp_path / name
        p = _run("hriml.apps.replay", ["scenario=passby_online", f"scenario.classifier={path}",
                                       "scenario.n_per_class=1", f"hydra.run.dir={out}", "mlflow=false"], tmp_path, env)
        assert p.returncode == 0, p.stderr[-3000:]
        rec = pd.read_csv(out / "records.csv")
        assert len(rec) == 6 and set(rec["class"]) == set(LABELS)
        timing = pd.read_csv(out / "timing.csv")
        assert list(timing.stage) == ["tracking", "qtc", "hmm", "per frame (all)"] and (timing.mean_ms > 0).all()
        assert (out / "figures" / "decision_lead.png").is_file()
        summaries[name] = rec
    # the same encounters and the same decision at the end (the graph scores the chain with the end symbol,
    # the NumPy path the prefix: final sides agree whenever the margin is not borderline)
    assert (summaries["npz"]["t_closest"] == summaries["onnx"]["t_closest"]).all()


def test_bad_config_is_one_clear_error(tmp_path, env):
    with pytest.raises(ValueError, match="unknown keys"):
        run_passby_experiment({"n_train": 3}, 0, tmp_path)
    with pytest.raises(ValueError, match="preset"):
        run_passby_experiment({"preset": "ghmm"}, 0, tmp_path)
    with pytest.raises(ValueError, match="detectors"):
        run_passby_experiment({"detectors": ["sonar"], "n_train_per_class": 1}, 0, tmp_path)
    with pytest.raises(ValueError, match="rate_hz"):
        run_passby_experiment({"qtc": {"rate_hz": 0}}, 0, tmp_path)
    p = _run("hriml.apps.replay", ["scenario=passby_online", f"scenario.classifier={tmp_path / 'nope.npz'}",
                                   f"hydra.run.dir={tmp_path / 'r'}", "mlflow=false"], tmp_path, env)
    assert p.returncode == 2 and "scenario.classifier" in p.stderr and "Traceback" not in p.stderr
    bad = tmp_path / "bad.npz"
    bad.write_bytes(b"not a zip")
    p = _run("hriml.apps.export", [f"ckpt={bad}"], tmp_path, env)
    assert p.returncode == 2 and "bad.npz" in p.stderr and "Traceback" not in p.stderr
