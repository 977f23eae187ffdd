"""The seed's (002) action recognizer: synthetic action data, the five-layer MLP, training, operator rules."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from hriml.data.actions import ACTIONS, make_action_dataset, normalise_2d
from hriml.models.action import UNKNOWN, ActionClassifier
from hriml.perception.operators import identify_operators, load_action_classifier
from hriml.sensing.frames import RigidTransform
from hriml.skeleton import PANOPTIC15
from hriml.training.action_module import train_action

J = PANOPTIC15.index


@pytest.fixture(scope="module")
def data():
    return make_action_dataset(200, seed=3, joint_dropout=0.0, pixel_noise=0.0)


def test_five_linear_layers_with_relu_between():
    net = ActionClassifier()
    mods = list(net.net)
    assert sum(isinstance(m, torch.nn.Linear) for m in net.modules()) == 5
    assert [type(m).__name__ for m in mods] == ["Linear", "ReLU"] * 4 + ["Linear"]
    assert mods[0].in_features == 45 and mods[-1].out_features == len(ACTIONS) == 4


def test_dataset_balanced_and_shaped(data):
    X, y, meta = data
    assert X.shape == (800, 15, 2) and X.dtype == np.float32 and y.dtype == np.int64
    assert np.bincount(y).tolist() == [200] * 4
    assert set(np.unique(meta["subject"])) == set(range(16))
    assert ACTIONS == ("T-Pose", "Sit", "Stand", "Operate")


def test_geometry_of_the_actions(data):
    _, y, meta = data
    P = meta["poses_world"].astype(np.float64)
    t = P[y == 0]
    # T-Pose: wrists at shoulder height (within 15 cm), far apart (> 1.2 m, about the arm span)
    for s in "lr":
        assert np.abs(t[:, J(f"{s}_wrist"), 2] - t[:, J(f"{s}_shoulder"), 2]).max() < 0.15
    assert np.linalg.norm(t[:, J("l_wrist")] - t[:, J("r_wrist")], axis=-1).min() > 1.2
    # elbows straight: shoulder-wrist distance = upper arm + forearm (within 1 %)
    sw = np.linalg.norm(t[:, J("l_wrist")] - t[:, J("l_shoulder")], axis=-1)
    se = np.linalg.norm(t[:, J("l_elbow")] - t[:, J("l_shoulder")], axis=-1)
    ew = np.linalg.norm(t[:, J("l_wrist")] - t[:, J("l_elbow")], axis=-1)
    assert np.all(sw > 0.99 * (se + ew))
    # Sit: pelvis 0.3-0.5 m lower than Stand; knees near 90 deg; Stand: wrists below the pelvis-ish level
    sit, stand = P[y == 1], P[y == 2]
    drop = stand[:, J("pelvis"), 2].mean() - sit[:, J("pelvis"), 2].mean()
    assert 0.3 < drop < 0.5
    th = sit[:, J("l_hip")] - sit[:, J("l_knee")]
    sh = sit[:, J("l_ankle")] - sit[:, J("l_knee")]
    knee = np.degrees(np.arccos(np.sum(th * sh, -1) / np.linalg.norm(th, axis=-1) / np.linalg.norm(sh, axis=-1)))
    assert 60 < knee.min() and knee.max() < 125
    assert np.all(stand[:, J("l_wrist"), 2] < stand[:, J("l_shoulder"), 2] - 0.4)
    # feet on the floor for the standing classes (ankle height 3-9 cm)
    for c in (0, 2):
        assert np.all((P[y == c][:, J("l_ankle"), 2] > 0.03) & (P[y == c][:, J("l_ankle"), 2] < 0.09))


def test_projection_matches_intrinsics_project(data):
    X, _, meta = data
    K = meta["intrinsics"]
    assert (K.width, K.height) == (455, 256)
    for i in (0, 250, 799):
        cam_from_world = RigidTransform.look_at(meta["eye"][i], meta["target"][i]).inverse()
        uv, z = K.project(cam_from_world.apply(meta["poses_world"][i].astype(np.float64)))
        vis = np.isfinite(X[i]).all(-1)
        assert vis[[J("neck"), J("pelvis")]].all() and np.all(z > 0)
        np.testing.assert_allclose(X[i][vis], uv[vis], atol=1e-2)
        assert np.all(K.in_image(uv) == vis)  # NaN exactly where the joint leaves the image
    d = np.linalg.norm((meta["eye"] - meta["poses_world"][:, J("pelvis")].astype(np.float64))[:, :2], axis=-1)
    assert d.min() >= 2.0 - 1e-6 and d.max() <= 5.0 + 1e-6
    assert meta["eye"][:, 2].min() >= 1.0 and meta["eye"][:, 2].max() <= 2.0


def test_normalise_2d_is_translation_and_scale_invariant(data):
    X, _, _ = data
    a = normalise_2d(X[:50])
    b = normalise_2d(X[:50] * 1.7 + np.array([30.0, -12.0], dtype=np.float32))
    np.testing.assert_allclose(a, b, atol=1e-4, equal_nan=True)
    np.testing.assert_allclose(a[:, J("neck")], 0.0, atol=1e-6)
    np.testing.assert_allclose(np.linalg.norm(a[:, J("pelvis")], axis=-1), 1.0, atol=1e-5)


def test_short_training_beats_chance_on_held_out_subjects(tmp_path):
    r = train_action(n_per_class=800, epochs=20, batch_size=128, seed=1, out_dir=tmp_path)
    assert r["accuracy"] > 80.0  # chance is 25 %
    assert min(r["per_class"].values()) > 50.0
    assert len(r["test_subjects"]) == 4 and r["n_test"] > 0
    assert (tmp_path / "confusion.csv").is_file() and (tmp_path / "confusion.md").is_file()
    header = (tmp_path / "confusion.csv").read_text().splitlines()[0]
    assert header == "true\\predicted,T-Pose,Sit,Stand,Operate,n"
    ck = torch.load(tmp_path / "action_classifier.pt", weights_only=True)
    assert ck["hparams"]["hidden"] == [256, 256, 128, 64]
    net = load_action_classifier(tmp_path / "action_classifier.pt")
    X, _, _ = make_action_dataset(40, seed=9)
    np.testing.assert_array_equal(net.predict(X), r["model"].predict(X))


def test_missing_joints_handled_as_documented(data):
    X, _, _ = data
    net = ActionClassifier()
    x = X[:4].copy()
    x[0, J("l_wrist")] = np.nan  # a missing limb joint: still classified
    x[1, J("neck")] = np.nan  # no neck: cannot be normalised -> unknown
    x[2, J("pelvis")] = np.nan
    lab = net.predict(x)
    assert lab.dtype == np.int64 and lab[0] in range(4) and lab[3] in range(4)
    assert lab[1] == UNKNOWN and lab[2] == UNKNOWN
    p = net.predict_proba(x)
    assert np.isfinite(p[[0, 3]]).all() and np.isnan(p[[1, 2]]).all()


def test_bad_shapes_raise_naming_them():
    net = ActionClassifier()
    with pytest.raises(ValueError, match=r"X_pixels.*\(N, 15, 2\).*\(4, 17, 2\)"):
        net.predict(np.zeros((4, 17, 2)))
    with pytest.raises(ValueError, match=r"X_pixels.*\(3, 15, 3\)"):
        net.predict(np.zeros((3, 15, 3)))
    with pytest.raises(ValueError, match=r"normalise_2d.*\(15,\)"):
        normalise_2d(np.zeros(15))
    assert net.predict(np.ones((15, 2)) * np.arange(15)[:, None]).shape == (1,)


def test_identify_operators_rules():
    T, St, Op = "T-Pose", "Stand", "Operate"
    frames = [{1: St, 2: Op}, {1: St, 2: T, 3: T}, {1: T, 3: St}, {4: T}]
    assert identify_operators(frames, 1) == {2}  # the first T-poser; later T-poses ignored
    assert identify_operators(frames, 2) == {2, 3}  # two T-posers in one frame fill both places
    assert identify_operators(frames, 3) == {1, 2, 3}
    assert identify_operators(frames, 5) == {1, 2, 3, 4}  # fewer T-posers than places
    assert identify_operators(frames, 0) == set()
    # per-person label sequences, integer labels (0 = T-Pose), None = absent
    per_person = {"a": [2, 2, 0, 3], "b": [0, 3, 3, 0], "c": [None, None, 0, None]}
    assert identify_operators(per_person, 1) == {"b"}
    assert identify_operators(per_person, 2) == {"a", "b"}
    # a person T-posing again does not take a second place
    assert identify_operators([{1: T}, {1: T}, {2: T}], 2) == {1, 2}
    with pytest.raises(ValueError, match="n_operators"):
        identify_operators(frames, -1)
    with pytest.raises(ValueError, match="frame 0"):
        identify_operators([[1, 2]], 1)


def test_train_action_task_writes_the_run_and_logs_to_mlflow(tmp_path, monkeypatch):
    """``hriml-train task=action``'s function on a small composed config, with a temporary SQLite MLflow store."""
    import json

    from hydra import compose, initialize_config_module
    from mlflow.tracking import MlflowClient

    from hriml.training.runner import run_task
    from hriml.training.tasks import ActionTask

    store = f"sqlite:///{tmp_path / 'mlflow.db'}"
    monkeypatch.setenv("MLFLOW_TRACKING_URI", store)
    monkeypatch.chdir(tmp_path)
    with initialize_config_module("hriml.conf", version_base="1.3"):
        cfg = compose("train", overrides=["task=action", "action.n_per_class=120", "action.epochs=3",
                                          "action.batch_size=64", "action.log_every=1", "seed=2"])
    assert cfg.action.lr == 0.003 and cfg.logger.experiment_name == "hriml-action" and cfg.logger.enabled
    run = tmp_path / "run"
    from mlflow.tracking._tracking_service import utils as state  # MLflow's global URI, which has no getter

    before = state._tracking_uri
    m = run_task(ActionTask(), cfg, run)
    assert state._tracking_uri == before, "the run left MLflow's global tracking URI changed (Lightning sets it)"
    for f in ("action_classifier.pt", "confusion.csv", "confusion.md", "metrics.json"):
        assert (run / f).is_file(), f
    saved = json.loads((run / "metrics.json").read_text())
    assert saved["accuracy"] == pytest.approx(m["accuracy"]) and 0 <= m["accuracy"] <= 100
    assert {f"per_class/{a}" for a in ACTIONS} <= set(saved) and saved["n_train"] > 0 and saved["n_test"] > 0
    assert len(saved["test_subjects"]) == 4 and saved["train_time_s"] > 0 and saved["epochs"] == 3
    net = load_action_classifier(run / "action_classifier.pt")
    X, _, _ = make_action_dataset(10, seed=5)
    assert set(net.predict(X).tolist()) <= {UNKNOWN, 0, 1, 2, 3}
    client = MlflowClient(tracking_uri=store)
    r = client.get_run(saved["mlflow_run_id"])
    assert r.data.metrics["test/accuracy"] == pytest.approx(m["accuracy"])
    assert r.data.params["action.epochs"] == "3" and len(client.get_metric_history(r.info.run_id, "train/loss")) == 3
    artifacts = {a.path for a in client.list_artifacts(r.info.run_id)}
    assert {"action_classifier.pt", "metrics.json", "confusion.md"} <= artifacts


def test_train_action_task_without_mlflow_and_bad_keys(tmp_path):
    from hydra import compose, initialize_config_module
    from omegaconf import open_dict

    from hriml.training.runner import run_task
    from hriml.training.tasks import ActionTask

    with initialize_config_module("hriml.conf", version_base="1.3"):
        cfg = compose("train", overrides=["task=action", "action.n_per_class=40", "action.epochs=1", "logger=none"])
    m = run_task(ActionTask(), cfg, tmp_path)
    assert "mlflow_run_id" not in m and (tmp_path / "action_classifier.pt").is_file()
    with open_dict(cfg):
        cfg.action.epochz = 3
    with pytest.raises(ValueError, match=r"action: unknown keys \['epochz'\]"):
        run_task(ActionTask(), cfg, tmp_path)


def _action_cfg(*overrides: str):
    from hydra import compose, initialize_config_module

    with initialize_config_module("hriml.conf", version_base="1.3"):
        return compose("train", overrides=["task=action", "action.n_per_class=120", "action.epochs=4",
                                           "action.batch_size=64", "logger=none", "seed=2", *overrides])


def test_an_interrupted_action_run_resumes_to_the_weights_of_the_uninterrupted_one(tmp_path, monkeypatch):
    """Killed in its second epoch, the run keeps last.ckpt of the first; ``ckpt_path=last`` resumes from it and ends
    with the weights, losses and metrics of the run that was never killed (as the forecaster's resume test)."""
    import json

    import lightning as L
    from lightning.pytorch.utilities.exceptions import SIGTERMException

    from hriml.training import runner
    from hriml.training.checkpoint import load_checkpoint
    from hriml.training.tasks import ActionTask

    class KillAt(L.Callback):  # stops the run at a step the way Lightning stops it on SIGTERM
        def on_train_batch_end(self, trainer, *args):
            if trainer.global_step == 8:  # 360 samples in batches of 64: 6 steps an epoch
                raise SIGTERMException()

    whole, killed = tmp_path / "whole", tmp_path / "killed"
    m_whole = runner.run_task(ActionTask(), _action_cfg(), whole)
    real = runner.lightning_trainer

    def with_kill(c, run_dir, **kw):
        trainer, mlf, callbacks = real(c, run_dir, **kw)
        trainer.callbacks.append(KillAt())
        return trainer, mlf, callbacks

    monkeypatch.setattr(runner, "lightning_trainer", with_kill)
    with pytest.raises(SIGTERMException):
        runner.run_task(ActionTask(), _action_cfg(), killed)
    ck = load_checkpoint(killed / "checkpoints" / "last.ckpt")
    assert (ck["epoch"], ck["global_step"]) == (0, 6) and not (killed / "action_classifier.pt").exists()
    monkeypatch.setattr(runner, "lightning_trainer", real)
    m_resumed = runner.run_task(ActionTask(), _action_cfg("ckpt_path=last"), killed)
    a, b = (torch.load(r / "action_classifier.pt", weights_only=True)["state_dict"] for r in (whole, killed))
    assert a.keys() == b.keys() and all(torch.equal(a[k], b[k]) for k in a)
    assert load_checkpoint(killed / "checkpoints" / "last.ckpt")["global_step"] == 24
    same = {k for k in m_whole if not k.endswith("time_s") and k != "checkpoint"}
    assert {k: m_resumed[k] for k in same} == {k: m_whole[k] for k in same} and m_resumed["epochs"] == 4
    assert json.loads((killed / "metrics.json").read_text())["final_train_loss"] == m_whole["final_train_loss"]
    assert (killed / "confusion.csv").read_text() == (whole / "confusion.csv").read_text()


def test_action_run_keeps_last_ckpt_and_ckpt_path_needs_one(tmp_path):
    from hriml.training.runner import run_task
    from hriml.training.tasks import ActionTask

    cfg = _action_cfg("action.epochs=2")
    assert cfg.trainer.max_epochs == 2 and cfg.callbacks.epoch_checkpoint.filename == "last"
    run_task(ActionTask(), cfg, tmp_path)
    assert sorted(p.name for p in (tmp_path / "checkpoints").iterdir()) == ["last.ckpt"]
    with pytest.raises(FileNotFoundError, match="ckpt_path=last: no checkpoint"):
        run_task(ActionTask(), _action_cfg("ckpt_path=last"), tmp_path / "elsewhere")
