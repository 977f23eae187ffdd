"""MOT evaluation of the people tracker on simulated office scenes (seed 003 §II-B)."""

from __future__ import annotations

import motmetrics as mm
import numpy as np
import pandas as pd
import pytest

from hriml.bench import people_tracking as B
from hriml.perception import people_tracking_eval as E

SEED_CONFIG = {  # seed 003 §II-E's YAML with the two detectors of §II-A
    "filter_type": "UKF",
    "cv_noise_params": {"x": 1.4, "y": 1.4},
    "detectors": {
        "leg_detector": {"cartesian_noise_params": {"x": 0.2, "y": 0.2}, "matching_algorithm": "NNJPDA"},
        "upper_body_detector": {"cartesian_noise_params": {"x": 0.5, "y": 0.5}, "matching_algorithm": "NNJPDA"},
    },
}


def _summary(acc):
    return mm.metrics.create().compute(
        acc, metrics=["num_switches", "num_false_positives", "num_misses", "num_matches", "motp", "mota"], name="a"
    ).iloc[0]


def _walk(frames=10):
    """Two people walking side by side along +x, 2 m apart."""
    t = np.arange(frames)
    a = np.column_stack([0.5 * t, np.zeros(frames)])
    return np.stack([a, a + [0.0, 2.0]], 1)


def test_score_counts_id_switch_when_tracks_swap():
    gt = _walk()
    acc = mm.MOTAccumulator(auto_id=False)
    for f in range(10):
        hyp_ids = [7, 8] if f < 5 else [8, 7]  # the tracker swaps its two identities at frame 5
        E.score_frame(acc, np.array([0, 1]), gt[f], np.array(hyp_ids), gt[f] + 0.1, frameid=f)
    s = _summary(acc)
    assert s["num_switches"] == 2 and s["num_false_positives"] == 0 and s["num_misses"] == 0
    assert s["motp"] == pytest.approx(0.1 * np.sqrt(2))


def test_score_counts_switch_on_new_track_and_none_when_stable():
    gt = _walk()[:, :1]
    acc = mm.MOTAccumulator(auto_id=False)
    for f in range(10):
        E.score_frame(acc, np.array([0]), gt[f], np.array([3 if f < 4 else 4]), gt[f], frameid=f)
    assert _summary(acc)["num_switches"] == 1  # a new track replaces the old one
    acc = mm.MOTAccumulator(auto_id=False)
    for f in range(10):
        hyp = [] if f == 4 else [3]  # a one-frame gap with the same id afterwards is not a switch
        E.score_frame(acc, np.array([0]), gt[f], np.array(hyp), gt[f][: len(hyp)], frameid=f)
    s = _summary(acc)
    assert s["num_switches"] == 0 and s["num_misses"] == 1


def test_score_gate_and_dont_care():
    acc = mm.MOTAccumulator(auto_id=False)
    gt = np.array([[0.0, 0.0]])
    E.score_frame(acc, np.array([0]), gt, np.array([1]), gt + [1.2, 0.0], gate_m=1.0, frameid=0)  # beyond gate
    E.score_frame(acc, np.array([0]), gt, np.array([1]), gt + [0.8, 0.0], gate_m=1.0, frameid=1)  # inside
    s = _summary(acc)
    assert s["num_false_positives"] == 1 and s["num_misses"] == 1 and s["num_matches"] == 1
    assert s["motp"] == pytest.approx(0.8)
    # a track on a person outside the perception area is ignored; one on nobody is a false positive
    acc = mm.MOTAccumulator(auto_id=False)
    gt2 = np.array([[0.0, 0.0], [20.0, 0.0]])
    hyp = np.array([[0.1, 0.0], [20.1, 0.0], [10.0, 0.0]])
    E.score_frame(acc, np.array([0, 1]), gt2, np.array([5, 6, 7]), hyp, care=np.array([True, False]), frameid=0)
    s = _summary(acc)
    assert s["num_matches"] == 1 and s["num_false_positives"] == 1 and s["num_misses"] == 0


def test_roi_is_laser_area():
    pose = np.array([0.0, 0.0, np.pi / 2])  # facing +y: the blind 90 deg sector is towards -y
    xy = np.array([[0.0, 7.9], [0.0, 8.1], [0.0, -2.0], [2.0, 0.0], [1.0, -1.2]])
    assert E._in_roi(xy, pose).tolist() == [True, False, False, True, False]


def test_tracker_config_for_overrides_and_restricts():
    cfg = E.tracker_config_for(["leg_detector"], "NN", SEED_CONFIG)
    assert list(cfg.detectors) == ["leg_detector"] and cfg.detectors["leg_detector"].matching_algorithm == "NN"
    cfg = E.tracker_config_for(["leg_detector", "upper_body_detector"], None, SEED_CONFIG)
    assert {d.matching_algorithm for d in cfg.detectors.values()} == {"NNJPDA"}
    with pytest.raises(ValueError, match="not in the tracker config"):
        E.tracker_config_for(["sonar"], None, SEED_CONFIG)


def test_packaged_config_has_the_detectors():
    base = E.load_default_config()
    assert {"leg_detector", "upper_body_detector"} <= set(base["detectors"])
    E.tracker_config_for(["leg_detector", "upper_body_detector"], "NNJPDA", base)


def test_end_to_end_tiny(tmp_path, capsys):
    B.main(["--seeds", "0", "--duration", "12", "--people", "3", "--out", str(tmp_path)])
    lines = [ln for ln in capsys.readouterr().out.splitlines() if ln.startswith("seed 0 ")]
    assert len(lines) == len(E.DETECTOR_SETS)  # one progress line per run
    tab = pd.read_csv(tmp_path / "table.csv")
    assert tab["set"].tolist() == list(E.DETECTOR_SETS)
    assert set(tab.loc[tab["set"] == "both_NN", "matching"]) == {"NN"}
    assert set(tab.loc[tab["set"] == "both_NNJPDA", "matching"]) == {"NNJPDA"}
    assert (tab["MOTA"] <= 1).all() and ((tab["IDF1"] >= 0) & (tab["IDF1"] <= 1)).all()
    motp = tab.set_index("set")["MOTP_m"]  # NaN where a set matched nobody (upper body, short scene)
    assert motp[["legs", "both_NN", "both_NNJPDA"]].notna().all()
    assert (motp.dropna() >= 0).all() and (motp.dropna() <= 1.0).all()
    assert (tab["updates_per_s"] > 0).all() and (tab["tracks_created"] >= 0).all()
    per = pd.read_csv(tmp_path / "table_per_seed.csv")
    assert (per["frames"] == 120).all()
    # both detectors feed the fused sets: more messages than either alone
    u = per.set_index("set")["updates"]
    assert u["both_NN"] == u["legs"] + u["upper_body"]
    for f in ("table.md", "README.md", "figures/office_scene.png"):
        assert (tmp_path / f).stat().st_size > 0
    assert "people_tracking_eval" in (tmp_path / "README.md").read_text()


def test_fusion_tracks_sitting_people_upper_body_misses():
    # fewer misses with both detectors than with the upper-body detector alone (it is blind to sitting people
    # and has a 58 deg field of view), on a short scene
    df, _ = E.run_all([1], 30.0, 4, sets=["upper_body", "both_NNJPDA"], base_config=SEED_CONFIG, verbose=False)
    fn = df.set_index("set")["FN"]
    assert fn["both_NNJPDA"] < fn["upper_body"]


def test_bad_input():
    with pytest.raises(ValueError, match="sets"):
        E.run_all([0], 5.0, 2, sets=["radar"], base_config=SEED_CONFIG)
    with pytest.raises(ValueError, match="n_people"):
        E.run_all([0], 5.0, 0, base_config=SEED_CONFIG)
    with pytest.raises(SystemExit):
        B.main(["--duration", "0"])
