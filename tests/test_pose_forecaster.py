"""The body-frame wrapper: round trips, equivariance, input checks."""

import math

import pytest
import torch

from hriml.models.pose_forecaster import PoseForecaster, canonical_frame
from hriml.models.seq2seq import Seq2SeqForecaster
from hriml.skeleton import INHARD17


def _rot_z(a):
    c, s = math.cos(a), math.sin(a)
    return torch.tensor([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _poses(b=3, t=12):
    g = torch.Generator().manual_seed(0)
    x = torch.randn(b, t, 17, 3, generator=g) * 0.3
    x[:, :, INHARD17.index("l_shoulder"), 0] += 0.2
    x[:, :, INHARD17.index("r_shoulder"), 0] -= 0.2
    return x


def test_canonical_frame_is_a_rotation_that_aligns_the_shoulders():
    last = _poses()[:, -1]
    r_sh, l_sh = INHARD17.index("r_shoulder"), INHARD17.index("l_shoulder")
    origin, rot = canonical_frame(last, r_sh, l_sh)
    eye = torch.eye(3).expand(3, 3, 3)
    assert torch.allclose(rot @ rot.transpose(1, 2), eye, atol=1e-6)
    assert torch.allclose(torch.linalg.det(rot), torch.ones(3), atol=1e-6)
    d = torch.einsum("bk,bik->bi", last[:, l_sh] - last[:, r_sh], rot)
    assert torch.allclose(d[:, 1], torch.zeros(3), atol=1e-6) and (d[:, 0] > 0).all()
    assert torch.allclose(origin, last.mean(1))


@pytest.mark.parametrize("mode", ["none", "translate", "translate_yaw"])
def test_to_body_and_back_is_the_identity(mode):
    fc = PoseForecaster(torch.nn.Identity(), "INHARD17", mode, scale=(0.3, 0.4, 0.5))
    x = _poses()
    y, o, r = fc.to_body(x)
    assert torch.allclose(fc.from_body(y, o, r), x, atol=1e-5)


def test_forecast_moves_and_turns_with_the_person():
    torch.manual_seed(0)
    net = Seq2SeqForecaster(n_features=51, t_out=5, hidden_size=16, time2vec=8).eval()
    fc = PoseForecaster(net, "INHARD17", "translate_yaw", scale=(0.3, 0.3, 0.5)).eval()
    x = _poses()
    rot, shift = _rot_z(1.1), torch.tensor([2.0, -1.0, 0.3])
    with torch.no_grad():
        y = fc(x)
        y2 = fc(x @ rot.T + shift)
    assert torch.allclose(y2, y @ rot.T + shift, atol=1e-4)


def test_check_input_names_what_is_wrong():
    fc = PoseForecaster(torch.nn.Identity(), "UPPER8")
    with pytest.raises(ValueError, match=r"\(B, T, 8, 3\) for layout UPPER8"):
        fc.check_input(torch.zeros(1, 30, 17, 3))
    with pytest.raises(ValueError, match="shorter than the model's input of 30"):
        fc.check_input(torch.zeros(1, 10, 8, 3), min_frames=30)
    bad = torch.zeros(1, 30, 8, 3)
    bad[0, 3, 2, 1] = float("nan")
    with pytest.raises(ValueError, match="NaN"):
        fc.check_input(bad)


def test_predict_takes_numpy_and_refuses_bad_windows():
    import numpy as np

    torch.manual_seed(0)
    net = Seq2SeqForecaster(n_features=51, t_out=4, hidden_size=8).eval()
    fc = PoseForecaster(net, "INHARD17", t_in=10)
    past = _poses(b=2, t=12).numpy()
    out = fc.predict(past)
    assert out.shape == (2, 4, 17, 3)
    np.testing.assert_allclose(fc.predict(past[0]), out[0], atol=1e-6)  # a single window, last 10 frames used
    np.testing.assert_allclose(out, fc(torch.from_numpy(past[:, -10:])).detach().numpy(), atol=1e-6)
    with pytest.raises(ValueError, match="shorter than the model's input of 10"):
        fc.predict(past[:, :5])
    with pytest.raises(ValueError, match=r"\(B, T, 17, 3\) for layout INHARD17"):
        fc.predict(past[:, :, :8])
