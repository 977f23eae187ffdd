"""The perception chain of seed 002 (CNN -> Algorithm 1 -> actions -> Algorithm 2 -> operators) on rendered
frames: the oracle maps give the people back, an untrained exported CNN runs, bad input is refused, the
multi-human task renders its people, run_task's perception hook reports the latency, and hriml-replay's
multihuman_perception scenario writes its files."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest

from hriml.data.actions import ACTIONS, normalise_2d
from hriml.data.scenes import make_scene_sequence, render
from hriml.perception.chain import STAGES, ChainResult, PerceptionChain
from hriml.sim.multihuman import _people, run_task, t_pose
from hriml.sim.perception_replay import ChainPerception, multihuman_camera, render_people

_TPOSE, _STAND = ACTIONS.index("T-Pose"), ACTIONS.index("Stand")


class TPoseRule:
    """A stand-in action classifier: T-Pose when both wrists are far out sideways (normalised 2D), else Stand."""

    def predict(self, X):
        Xn = normalise_2d(X)
        with np.errstate(invalid="ignore"):
            wide = (np.abs(Xn[:, 5, 0]) > 1.2) & (np.abs(Xn[:, 11, 0]) > 1.2)  # PANOPTIC15 l_wrist, r_wrist
        return np.where(wide, _TPOSE, _STAND).astype(np.int64)


def _image(r):
    return np.stack([r["depth"], r["thermal"]]).astype(np.float32)


def _well_formed(res: ChainResult):
    P = len(res)
    assert res.ids.shape == (P,) and res.joints_3d.shape == (P, 15, 3) and res.joints_2d.shape == (P, 15, 2)
    assert res.detected.shape == (P, 15) and res.actions.shape == (P,) and res.operators.shape == (P,)
    assert set(res.timings) == set(STAGES) and all(v >= 0 for v in res.timings.values())
    assert res.timings["total"] >= res.timings["cnn"] + res.timings["association"]


@pytest.mark.parametrize("seed", [0, 1])
def test_oracle_maps_recover_rendered_people_with_stable_ids(seed):
    sc = make_scene_sequence(3, 0.6, fps=10, seed=seed)
    chain = PerceptionChain(maps="ground_truth")
    ids_of, kept = {}, []
    for k in range(sc.n_frames):
        r = render(sc, k)
        res = chain.step(_image(r), sc.camera.intrinsics.K, truth=r)
        _well_formed(res)
        assert len(res) == int(r["visible"][:, 0].sum())  # everybody whose neck (the root) is visible
        for p in range(len(res)):
            err = np.linalg.norm(r["joints_3d"] - res.joints_3d[p], axis=-1)  # (true people, 15) metres
            g = int(np.nanargmin(np.nanmedian(err, axis=1)))
            assert np.nanmean(err[g]) < 0.05  # over the joints kept (a joint past a too-long bone is dropped)
            kept.append(np.isfinite(err[g]).mean())
            ids_of.setdefault(g, set()).add(int(res.ids[p]))
    # seed 1: Algorithm 1 links a hidden leg of one person to another person's peak; the bone check drops it
    assert min(kept) >= 0.7 and np.mean(kept) > 0.9
    assert ids_of and all(len(v) == 1 for v in ids_of.values())  # one id per person over the frames
    assert len({next(iter(v)) for v in ids_of.values()}) == len(ids_of)


def test_untrained_exported_cnn_runs_and_the_torch_net_too(tmp_path):
    import torch

    from hriml.models.pose3d import Pose3DNet
    from hriml.runtime.export_pose3d import export_pose3d

    torch.manual_seed(0)
    net = Pose3DNet(in_channels=2).eval()
    path = export_pose3d(net, tmp_path / "pose3d.onnx", checks=((1, 64, 96),))["path"]
    sc = make_scene_sequence(2, 0.2, fps=10, seed=0)
    r = render(sc, 0)
    for cnn in (path, net):
        chain = PerceptionChain(cnn, action=TPoseRule(), n_operators=1, threads=1)
        for _ in range(2):
            res = chain.step(_image(r), sc.camera.intrinsics.K)
            _well_formed(res)  # an untrained network may find nobody: still a well-formed result
            assert res.timings["cnn"] > 0


def test_bad_input_is_refused_and_an_empty_frame_is_well_formed(tmp_path):
    sc = make_scene_sequence(1, 0.2, fps=10, seed=0)
    r = render(sc, 0)
    K = sc.camera.intrinsics.K
    chain = PerceptionChain(maps="ground_truth")
    with pytest.raises(ValueError, match=r"image must be \(2, H, W\)"):
        chain.step(r["depth"], K, truth=r)  # one channel, no channel axis
    with pytest.raises(ValueError, match=r"image must be \(2, H, W\)"):
        chain.step(np.stack([r["depth"]] * 3), K, truth=r)
    bad = _image(r)
    bad[0, 3, 3] = np.nan
    with pytest.raises(ValueError, match="NaN"):
        chain.step(bad, K, truth=r)
    with pytest.raises(ValueError, match="K must be"):
        chain.step(_image(r), np.eye(2), truth=r)
    with pytest.raises(ValueError, match="needs truth"):
        chain.step(_image(r), K)
    with pytest.raises(ValueError, match="maps='cnn' needs a cnn"):
        PerceptionChain()
    with pytest.raises(ValueError, match="maps must be"):
        PerceptionChain(maps="oracle")
    with pytest.raises(FileNotFoundError, match="no such file"):
        PerceptionChain(tmp_path / "missing.onnx")
    nobody = {"joints_2d": np.zeros((0, 15, 2)), "joints_3d": np.zeros((0, 15, 3)), "visible": np.zeros((0, 15), bool)}
    res = chain.step(_image(r), K, truth=nobody)
    _well_formed(res)
    assert len(res) == 0 and res.joints_3d.shape == (0, 15, 3)


def test_the_multihuman_scene_shows_its_people_and_the_t_pose():
    cam = multihuman_camera()
    for task, n in (("safety_dynamic", 1), ("multi_operator", 2)):
        people = _people(task, 0, np.random.default_rng(0), 60.0)
        truth = np.stack([p.poses(1.0) for p in people])
        r = render_people(truth, cam)
        assert r["joints_3d"].shape == (n, 15, 3)
        for i in range(n):
            assert (r["person_id"] == i).sum() > 1500  # a body of thousands of pixels
            assert r["visible"][i, 0] and r["visible"][i].sum() >= 12  # neck and most joints seen
            assert 2.0 < r["joints_3d"][i, 0, 2] < 3.5  # in the CNN's training depth range (2-6 m)
    p = people[0]
    tp = t_pose(p.poses(-1.0), p.subject)
    wr, wl, sr, sl = tp[7], tp[10], tp[5], tp[8]  # INHARD17 wrists and shoulders
    assert abs(wr[2] - sr[2]) < 1e-9 and abs(wl[2] - sl[2]) < 1e-9  # arms horizontal
    assert np.linalg.norm(wr - wl) > np.linalg.norm(sr - sl) + 2 * p.subject.arm_length - 1e-6


def test_run_task_with_the_chain_reports_latency_and_identifies_the_operator():
    chain = PerceptionChain(maps="ground_truth")
    hook = ChainPerception(chain)
    res = run_task("safety_dynamic", seed=0, n_trajectories=1, max_time_s=20.0, perception=hook)
    assert res.metrics["trajectories"] == 1 and res.ticks
    ticks = pd.DataFrame(res.ticks)
    assert not ticks["registration"].any()  # no operator, no registration
    np.testing.assert_allclose(ticks["latency_ms"], ticks["total"] + ticks["control_ms"])
    assert (ticks["control_ms"] > 0).all() and {"render", "cnn", "association", "tracker"} <= set(ticks)
    rows = pd.DataFrame(hook.rows)
    assert rows["matched"].mean() > 0.95 and rows["mpjpe_mm"].max() < 50.0
    assert rows["id"].nunique() == 1  # one person, one id
    assert run_task("safety_dynamic", seed=0, n_trajectories=1, max_time_s=20.0).ticks is None
    # an operator registers by a T-pose before the task (the robot need not finish in 1 s)
    chain = PerceptionChain(maps="ground_truth", action=TPoseRule(), n_operators=1)
    hook = ChainPerception(chain)
    res = run_task("multi_operator", seed=0, n_blocks=1, max_time_s=1.0, perception=hook, registration_s=1.0)
    ticks = pd.DataFrame(res.ticks)
    assert ticks["registration"].sum() == 10 and ticks.loc[~ticks["registration"], "latency_ms"].notna().all()
    rows = pd.DataFrame(hook.rows)
    ids = {int(rows[(rows.person == i) & rows.matched]["id"].iloc[0]) for i in (0, 1)}
    assert len(ids) == 2 and chain.operator_ids == {min(ids)}  # both T-pose at once: the lowest id; quota 1


def test_replay_app_writes_the_perception_scenario(tmp_path):
    from hydra import compose, initialize_config_module

    from hriml.apps.replay import replay

    over = ["scenario=multihuman_perception", "mlflow=false", f"out_dir={tmp_path}", "scenario.n_trajectories=1",
            "scenario.max_time_s=20"]
    with initialize_config_module("hriml.conf", version_base="1.3"):
        cfg = compose("replay", overrides=over + ["scenario.maps=ground_truth"])
        no_model = compose("replay", overrides=over)
        unknown = compose("replay", overrides=over + ["+scenario.speedz=1"])
    with pytest.raises(ValueError, match=r"scenario.pose3d_model=<.onnx .* or scenario.maps=ground_truth"):
        replay(no_model)
    with pytest.raises(ValueError, match="unknown keys"):
        replay(unknown)
    summary = replay(cfg)
    for f in ("results.csv", "results.md", "timing.csv", "timing.md", "ticks.csv", "config.yaml", "summary.json",
              "figures/latency.png", "figures/frame.png"):
        assert (tmp_path / f).is_file(), f
    table = pd.read_csv(tmp_path / "results.csv")
    assert list(table["perception"]) == ["noisy truth (reference)", "chain (ground_truth)"]
    assert table.loc[1, "found_pct"] > 95 and table.loc[1, "mpjpe_mm"] < 50
    timing = pd.read_csv(tmp_path / "timing.csv").set_index("stage")
    assert timing.loc["end-to-end (frame -> command)", "p95_ms"] > 0
    assert json.loads((tmp_path / "summary.json").read_text())["latency_ms"]["mean_ms"] == pytest.approx(
        summary["latency_ms"]["mean_ms"])
