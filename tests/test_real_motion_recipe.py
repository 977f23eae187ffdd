"""The training options for real motion (issue 14): the pose + root loss, siMLPe's velocity term, left-right
mirroring and the training split's sampling phases. Each is checked against a closed form, not a run."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from hriml.data.datamodule import _phases
from hriml.data.sequence import MotionSequence, resample
from hriml.skeleton import get_layout
from hriml.training.forecast_module import ForecastModule, mirror_permutation

LAYOUT, T_IN, T_OUT = "UPPER8", 6, 4
NET = {"_target_": "hriml.models.simlpe.SiMLPe", "n_blocks": 1}


def _module(**kw) -> ForecastModule:
    return ForecastModule(net=NET, layout=LAYOUT, t_in=T_IN, t_out=T_OUT, fps=15.0, scale=(0.5, 0.5, 0.5), **kw)


def _poses(b: int = 3, t: int = T_OUT, seed: int = 0) -> torch.Tensor:
    return torch.randn(b, t, 8, 3, generator=torch.Generator().manual_seed(seed))


# --- the pose + root loss ---------------------------------------------------------------------------------------

def test_pose_root_loss_of_a_translated_prediction_is_the_translation():
    """A prediction off by one offset c for every joint has zero pose-relative error: the loss is |c| (metres)."""
    m = _module(loss="pose_root")
    y = _poses()
    c = torch.tensor([0.3, -0.4, 0.0]) / m.forecaster.scale  # 0.5 m, in the scaled body frame
    assert float(m._point_loss(y + c, y)) == pytest.approx(0.5, abs=1e-6)
    assert float(_module(loss="mpjpe")._point_loss(y + c, y)) == pytest.approx(0.5, abs=1e-6)


def test_pose_root_loss_of_a_wrong_pose_with_the_right_neck():
    """Neck right, every other joint off by its own offset: the loss is the mean of the offsets' lengths."""
    m = _module(loss="pose_root")
    y = _poses()
    off = torch.zeros(8, 3)
    off[1:, 2] = torch.arange(1, 8, dtype=torch.float32) * 0.1  # joint j off by 0.1 j m along z; neck (0) exact
    loss = m._point_loss(y + off / m.forecaster.scale, y)
    assert float(loss) == pytest.approx(float(np.mean(np.arange(1, 8) * 0.1)), abs=1e-6)


def test_velocity_term_ignores_a_constant_offset_and_measures_a_drift():
    """siMLPe Eq. 3: a constant offset has no velocity error; a drift of v per frame has velocity error |v|."""
    m = _module(loss="mpjpe", velocity_weight=2.0)
    y, scale = _poses(b=2, t=T_OUT), m.forecaster.scale
    const = y + torch.tensor([0.1, 0.0, 0.0]) / scale
    assert float(m._point_loss(const.diff(dim=1), y.diff(dim=1))) == pytest.approx(0.0, abs=1e-6)
    drift = y + torch.arange(T_OUT, dtype=torch.float32)[None, :, None, None] * torch.tensor([0.0, 0.0, 0.05]) / scale
    assert float(m._point_loss(drift.diff(dim=1), y.diff(dim=1))) == pytest.approx(0.05, abs=1e-6)


def test_velocity_weight_adds_exactly_its_term_to_the_training_loss():
    torch.manual_seed(0)
    past, future = _poses(b=4, t=T_IN, seed=1) + 1.0, _poses(b=4, t=T_OUT, seed=2) + 1.0
    base, vel = _module(loss="mpjpe"), _module(loss="mpjpe", velocity_weight=0.5)
    vel.load_state_dict(base.state_dict())
    x, origin, rot = base.forecaster.to_body(past)
    y = torch.einsum("btjk,bik->btji", future - origin[:, None, None, :], rot) / base.forecaster.scale
    pred = base.forecaster.net(x.reshape(4, T_IN, -1)).reshape(4, T_OUT, 8, 3)
    want = base._point_loss(pred, y) + 0.5 * base._point_loss(pred.diff(dim=1), y.diff(dim=1))
    torch.testing.assert_close(vel._loss(past, future), want)
    torch.testing.assert_close(base._loss(past, future), base._point_loss(pred, y))


# --- mirroring --------------------------------------------------------------------------------------------------

@pytest.mark.parametrize("layout", ["UPPER8", "INHARD17"])
def test_mirror_permutation_swaps_left_and_right_twins(layout):
    joints = get_layout(layout).joints
    perm = mirror_permutation(layout)
    assert sorted(perm) == list(range(len(joints)))
    assert [perm[p] for p in perm] == list(range(len(joints)))  # an involution
    for i, name in enumerate(joints):
        want = name.replace("l_", "r_") if name.startswith("l_") else name.replace("r_", "l_")
        assert joints[perm[i]] == want


def test_mirrored_batch_is_the_reflection_or_untouched_and_keeps_the_body_frame_convention():
    m = _module(mirror=True)
    x, y = _poses(b=64, t=T_IN, seed=3), _poses(b=64, t=T_OUT, seed=4)
    torch.manual_seed(0)
    mx, my = m._mirrored(x, y)
    perm = mirror_permutation(LAYOUT)
    reflected = x[:, :, perm] * torch.tensor([-1.0, 1.0, 1.0])
    flipped = torch.isclose(mx, reflected).flatten(1).all(1)
    kept = torch.isclose(mx, x).flatten(1).all(1)
    assert bool((flipped | kept).all()) and 10 < int(flipped.sum()) < 54  # about half, each one or the other
    torch.testing.assert_close(my[flipped], (y[:, :, perm] * torch.tensor([-1.0, 1.0, 1.0]))[flipped])
    torch.testing.assert_close(my[~flipped], y[~flipped])
    # a body-frame pose (right shoulder at -x, left at +x) stays one after mirroring
    lay = get_layout(LAYOUT)
    pose = torch.zeros(1, 1, 8, 3)
    pose[0, 0, lay.index("r_shoulder"), 0], pose[0, 0, lay.index("l_shoulder"), 0] = -0.2, 0.2
    pose[0, 0, lay.index("r_wrist")] = torch.tensor([-0.3, 0.1, -0.4])
    mirrored = pose[:, :, perm] * torch.tensor([-1.0, 1.0, 1.0])
    assert float(mirrored[0, 0, lay.index("l_shoulder"), 0]) == pytest.approx(0.2)
    torch.testing.assert_close(mirrored[0, 0, lay.index("l_wrist")], torch.tensor([0.3, 0.1, -0.4]))


def test_mirroring_only_while_training():
    m, plain = _module(mirror=True), _module()
    with torch.no_grad():  # a fresh siMLPe is zero-velocity, whose error a mirror image leaves unchanged
        for p in m.parameters():
            p.add_(0.3 * torch.randn(p.shape, generator=torch.Generator().manual_seed(p.numel())))
    plain.load_state_dict(m.state_dict())
    past, future = _poses(b=8, t=T_IN, seed=5) + 1.0, _poses(b=8, t=T_OUT, seed=6) + 1.0
    m.eval(), plain.eval()
    torch.testing.assert_close(m._loss(past, future), plain._loss(past, future))
    m.train(), plain.train()
    torch.manual_seed(1)
    assert not torch.allclose(m._loss(past, future), plain._loss(past, future))


# --- bad settings ---------------------------------------------------------------------------------------------

@pytest.mark.parametrize("kw,match", [({"loss": "l1"}, "model.loss"), ({"velocity_weight": -1.0}, "velocity_weight"),
                                      ({"velocity_weight": float("nan")}, "velocity_weight"),
                                      ({"mirror": "yes"}, "augment.mirror")])
def test_bad_recipe_settings_are_refused(kw, match):
    with pytest.raises(ValueError, match=match):
        _module(**kw)


# --- sampling phases ------------------------------------------------------------------------------------------

def _seq(n: int = 240, fps: float = 120.0) -> MotionSequence:
    t = np.arange(n, dtype=np.float32) / fps
    poses = np.zeros((n, 8, 3), np.float32)
    poses[:, :, 0] = t[:, None]  # x = time in seconds: a resampled frame's x is its own time stamp
    return MotionSequence(poses=poses, fps=fps, layout=LAYOUT, subject="S", source="s.bvh")


def test_phases_start_at_evenly_spaced_times_within_one_output_frame():
    seqs = _phases(_seq(), 15.0, 8)
    assert len(seqs) == 8 and all(s.fps == 15.0 for s in seqs)
    starts = [float(s.poses[0, 0, 0]) for s in seqs]
    np.testing.assert_allclose(starts, np.arange(8) / 120.0, atol=1e-6)  # source frames 0..7
    for s, t0 in zip(seqs, starts):
        np.testing.assert_allclose(s.poses[:, 0, 0], t0 + np.arange(len(s)) / 15.0, atol=1e-5)
    assert _phases(_seq(), 15.0, 1)[0].poses.shape == resample(_seq(), 15.0).poses.shape


def test_bad_phases_and_start_times_are_refused():
    with pytest.raises(ValueError, match="data.train_phases"):
        _phases(_seq(), 15.0, 0)
    with pytest.raises(ValueError, match="start_s"):
        resample(_seq(), 15.0, start_s=-0.1)
