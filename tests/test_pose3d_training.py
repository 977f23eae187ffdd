"""Training and evaluating the 3D pose CNN (``hriml-train task=pose3d``): data splits, the evaluation protocol
on ground-truth maps, one tiny end-to-end run with resume, bad input."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import numpy as np
import pandas as pd
import pytest
import torch
from hydra import compose, initialize_config_module

from hriml.data.pose3d_frames import SceneFrames
from hriml.models.pose3d import Pose3DNet, limbs_of, pose3d_loss
from hriml.training.pose3d_module import (
    Pose3DModule,
    _records_from_maps,
    load_pose3d_net,
    match_people,
    occlusion_bin,
    order_comparison,
    summarise,
)

TINY = ["task=pose3d", "trainer.max_steps=6", "trainer.val_check_interval=3", "pose3d.data.train_scenes=4",
        "pose3d.data.val_scenes=1", "pose3d.data.test_scenes=2", "pose3d.data.frames_per_scene=2",
        "pose3d.data.batch_size=2", "pose3d.net.width=0.5", "pose3d.net.head_channels=16", "pose3d.net.stages=1",
        "pose3d.net.res_blocks=1"]


def _oracle_maps(ds: SceneFrames, idx) -> dict:
    t = [ds.targets(k) for k in idx]
    return {k: np.stack([ti[k] for ti in t]) for k in ("heatmaps", "pafs", "locmaps")}


def test_splits_use_disjoint_scene_seeds_and_cycle_people_counts():
    tr = SceneFrames(4, frames_per_scene=1, split="train", seed=3)
    te = SceneFrames(4, frames_per_scene=1, split="test", seed=3)
    assert [f["n_people"] for f in tr.frames] == [1, 2, 3, 4]
    a = np.concatenate([f["joints_3d"].reshape(-1, 3) for f in tr.frames])
    b = np.concatenate([f["joints_3d"].reshape(-1, 3) for f in te.frames])
    assert a.shape == b.shape and not np.allclose(a, b)
    image, target = tr[3]
    assert image.shape == (2, 256, 455) and image.dtype == torch.float32
    assert target["heatmaps"].shape == (15, 32, 57) and target["locmaps"].shape == (45, 32, 57)
    # the depth channel is metres along the optical axis, the thermal one an intensity
    assert 1.5 < float(image[0].min()) and float(image[0].max()) < 9.0 and float(image[1].max()) < 1.3


def test_the_data_targets_are_on_the_networks_map_grid_and_limbs():
    """hriml.data may not import the network: its map grid and PAF limbs must stay the network's own."""
    from hriml.data.pose3d_frames import map_size, pose_limbs

    assert pose_limbs() == limbs_of()
    assert all(map_size(h, w) == Pose3DNet.map_size(h, w) for h in range(8, 300, 7) for w in range(8, 500, 11))
    ds = SceneFrames(1, frames_per_scene=1)
    assert ds.map_hw == Pose3DNet.map_size(*ds.images[0].shape[1:]) and ds.limbs == limbs_of()


def test_bad_dataset_arguments_are_named():
    with pytest.raises(ValueError, match="people"):
        SceneFrames(2, people=(0, 5))
    with pytest.raises(ValueError, match="channels"):
        SceneFrames(2, channels=("rgb",))
    with pytest.raises(ValueError, match="split"):
        SceneFrames(2, split="dev")


def test_match_people_is_the_optimal_assignment_with_a_distance_gate():
    t = np.zeros((2, 3, 2))
    t[1] += 100.0
    ok = np.ones((2, 3), bool)
    p = np.stack([t[1] + 2.0, t[0] + 1.0, t[0] + 300.0])  # predicted 0 is true 1, predicted 1 is true 0
    pairs = match_people(t, ok, p, np.ones((3, 3), bool), match_px=20.0)
    assert sorted(pairs) == [(0, 1), (1, 0)]
    assert match_people(t, ok, p[2:], np.ones((1, 3), bool), 20.0) == []  # too far: no match
    assert match_people(t, ok, p[:0], np.ones((0, 3), bool), 20.0) == []  # nobody found


def test_evaluation_on_ground_truth_maps_recovers_the_people():
    ds = SceneFrames(8, frames_per_scene=2, split="test", seed=0)
    idx = range(len(ds))
    rec = _records_from_maps(_oracle_maps(ds, idx), ds.frames, ds.camera.intrinsics.K)
    assert set(rec["order"]) == {"depth", "paf"} and len(rec) == 2 * sum(len(f["joints_3d"]) for f in ds.frames)
    found = rec[rec["matched"] & (rec["occlusion_bin"] == "none")]
    assert len(found) > 5 and found["mpjpe_mm"].median() < 10.0  # maps written from the truth: mm-level error
    unocc = rec[rec["occlusion_bin"] == "none"]
    assert unocc["matched"].mean() > 0.9
    tables = summarise(rec)
    assert set(tables) == {"overall", "by_occlusion", "by_people"}
    assert list(tables["by_people"].query("order == 'depth'")["n_people"]) == [1, 2, 3, 4]
    comp = order_comparison(rec)
    assert comp["occlusion"].iloc[-1] == "all" and {"mpjpe_mm_depth", "mpjpe_mm_paf"} <= set(comp.columns)
    assert occlusion_bin(0.0) == "none" and occlusion_bin(0.2) == "light" and occlusion_bin(0.9) == "heavy"


def test_a_frame_without_people_gives_no_detections_and_no_error():
    maps = {"heatmaps": np.zeros((1, 15, 32, 57)), "pafs": np.zeros((1, 28, 32, 57)),
            "locmaps": np.zeros((1, 45, 32, 57))}
    frame = {"scene": 0, "frame": 0, "n_people": 0, "joints_2d": np.zeros((0, 15, 2)),
             "joints_3d": np.zeros((0, 15, 3)), "visible": np.zeros((0, 15), bool)}
    rec = _records_from_maps(maps, [frame], np.eye(3))
    assert isinstance(rec, pd.DataFrame) and len(rec) == 0


def test_the_loss_falls_when_the_network_fits_a_few_frames():
    torch.manual_seed(0)
    ds = SceneFrames(2, frames_per_scene=1, split="train", seed=1)
    x = torch.stack([ds[k][0] for k in range(len(ds))])
    tg = {k: torch.stack([ds[i][1][k] for i in range(len(ds))]) for k in ds[0][1]}
    m = Pose3DModule(net={"width": 0.5, "stages": 2, "head_channels": 16, "res_blocks": 1}, w_2d=50.0, lr=3e-3)
    opt = torch.optim.Adam(m.parameters(), lr=3e-3)
    losses = []
    for _ in range(40):
        out = m.net(x)
        loss = pose3d_loss(out, tg, 50.0, 1.0, 0.1, loc_mask=tg["loc_mask"])
        opt.zero_grad()
        loss["total"].backward()
        opt.step()
        losses.append(float(loss["total"].detach()))
    assert losses[-1] < 0.2 * losses[0]


def test_pose3d_module_rejects_a_foreign_kind():
    with pytest.raises(ValueError, match="kind"):
        Pose3DModule(kind="something/else")


def test_coordinate_channels_let_the_3d_branch_see_where_it_is():
    net = Pose3DNet(width=0.5, stages=1, head_channels=16, res_blocks=1)
    g = net._coords(torch.zeros(2, 4, 32, 57))
    assert g.shape == (2, 2, 32, 57)
    assert torch.allclose(g[0, 0, 0], g[0, 0, 31]) and float(g[0, 0, 0, 0]) == pytest.approx(-28 / 32)
    assert float(g[0, 1, 0, 0]) == pytest.approx(-15.5 / 32) and float(g[0, 1].mean()) == pytest.approx(0.0, abs=1e-6)


@pytest.fixture(scope="module")
def tiny_run(tmp_path_factory):
    work = tmp_path_factory.mktemp("pose3d")
    env = dict(os.environ, MLFLOW_TRACKING_URI=f"sqlite:///{work / 'mlflow.db'}", HYDRA_FULL_ERROR="0")
    run = work / "run"
    p = subprocess.run([sys.executable, "-m", "hriml.apps.train", *TINY, f"hydra.run.dir={run}"], cwd=work, env=env,
                       capture_output=True, text=True, timeout=600)
    assert p.returncode == 0, p.stderr[-3000:]
    return run, env, work, p


def test_tiny_pose3d_run_writes_its_tables_checkpoint_and_mlflow_run(tiny_run):
    run, env, work, p = tiny_run
    for f in ["config.yaml", "metrics.json", "summary.md", "summary.csv", "by_occlusion.csv", "by_people.csv",
              "order_comparison.md", "association_time.csv", "records.csv", "checkpoints/best.ckpt",
              "checkpoints/last.ckpt"]:
        assert (run / f).is_file(), f
    m = json.loads((run / "metrics.json").read_text())
    assert m["task"] == "pose3d" and m["steps"] == 6 and "depth/detected_pct" in m and m.get("mlflow_run_id")
    net = load_pose3d_net(run / "checkpoints" / "best.ckpt")
    assert isinstance(net, Pose3DNet) and not net.training and net.stages_2d[0][-1].out_channels == 15 + 28
    rec = pd.read_csv(run / "records.csv")
    assert set(rec["order"]) == {"depth", "paf"} and set(rec["n_people"]) <= {1, 2, 3, 4}
    import mlflow

    client = mlflow.tracking.MlflowClient(tracking_uri=env["MLFLOW_TRACKING_URI"])
    r = client.get_run(m["mlflow_run_id"])
    assert "test/depth/detected_pct" in r.data.metrics


def test_tiny_pose3d_run_resumes_from_last(tiny_run):
    run, env, work, _ = tiny_run
    p = subprocess.run([sys.executable, "-m", "hriml.apps.train", *TINY, "trainer.max_steps=8", f"hydra.run.dir={run}",
                        "ckpt_path=last", "logger.enabled=false"], cwd=work, env=env, capture_output=True, text=True,
                       timeout=600)
    assert p.returncode == 0, p.stderr[-3000:]
    assert json.loads((run / "metrics.json").read_text())["steps"] == 8


def test_a_finished_run_is_re_evaluated_in_place(tiny_run):
    run, env, work, _ = tiny_run
    (run / "summary.md").unlink()
    p = subprocess.run([sys.executable, "-m", "hriml.apps.bench", "pose3d-reevaluate", str(run)], cwd=work, env=env,
                       capture_output=True, text=True, timeout=600)
    assert p.returncode == 0, p.stderr[-3000:]
    assert (run / "summary.md").is_file() and "depth/mpjpe_mm" in json.loads((run / "metrics.json").read_text())
    bad = subprocess.run([sys.executable, "-m", "hriml.apps.bench", "pose3d-reevaluate", str(work)], cwd=work, env=env,
                         capture_output=True, text=True, timeout=600)
    assert bad.returncode == 2 and "no config.yaml" in bad.stderr


def test_load_pose3d_net_refuses_other_checkpoints(tmp_path):
    bad = tmp_path / "f.ckpt"
    torch.save({"state_dict": {}, "hyper_parameters": {"kind": "hriml.forecaster/1"}}, bad)
    with pytest.raises(ValueError, match="3D pose CNN"):
        load_pose3d_net(bad)
    with pytest.raises(FileNotFoundError):
        load_pose3d_net(tmp_path / "nope.ckpt")


def test_an_unknown_pose3d_key_is_named(tmp_path):
    from hriml.apps.train import train

    with initialize_config_module("hriml.conf", version_base="1.3"):
        cfg = compose("train", overrides=[*TINY, "+pose3d.net.widht=2", "logger.enabled=false",
                                          f"+run_dir={tmp_path}"])
    with pytest.raises(ValueError, match=r"pose3d.net: unknown keys \['widht'\]"):
        train(cfg)


def test_task_config_composes():
    with initialize_config_module("hriml.conf", version_base="1.3"):
        cfg = compose("train", overrides=["task=pose3d"])
        assert cfg.task.name == "pose3d" and cfg.callbacks.model_checkpoint.monitor == "val/mpjpe_mm"
        assert cfg.pose3d.loss.w_sup == 0.1 and cfg.logger.experiment_name == "hriml-pose3d"
        assert compose("train").task.name == "forecast"
