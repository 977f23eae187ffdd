"""Bad input to the multi-person perception pieces (issue 6): a wrong image, a frame with nobody, joints with
zero confidence, an empty sequence -> one clear error or an empty, well-formed result."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from hriml.models.action import UNKNOWN, ActionClassifier
from hriml.models.pose3d import Pose3DNet
from hriml.perception.pose3d_inference import associate
from hriml.perception.skeleton_tracker import SkeletonTracker


@pytest.fixture(scope="module")
def net():
    return Pose3DNet(width=0.5, stages=1, head_channels=16, res_blocks=1).eval()


def test_an_image_with_the_wrong_channels_or_size_is_named(net):
    with pytest.raises(ValueError, match=r"expected \(B, 2, H, W\)"):
        net(torch.zeros(1, 3, 64, 64))  # RGB into a depth + thermal network
    with pytest.raises(ValueError, match=r"expected \(B, 2, H, W\)"):
        net(torch.zeros(2, 64, 64))  # no batch axis
    with pytest.raises(ValueError, match="at least 32 x 32"):
        net(torch.zeros(1, 2, 16, 200))
    assert net.predict(torch.zeros(1, 2, 64, 96))["heatmaps"].shape == (1, 15, 8, 12)


def test_a_frame_with_nobody_gives_no_people():
    z = np.zeros
    assert associate(z((15, 32, 57)), z((28, 32, 57)), z((45, 32, 57)), np.eye(3)) == []


def test_joints_with_zero_confidence_give_the_unknown_label():
    clf = ActionClassifier()
    X = np.full((3, 15, 2), np.nan)  # no joint detected
    assert list(clf.predict(X)) == [UNKNOWN] * 3
    p = clf.predict_proba(X)
    assert p.shape == (3, 4) and np.isnan(p).all()
    assert clf.predict(np.zeros((0, 15, 2))).shape == (0,)  # nobody in the frame
    with pytest.raises(ValueError, match="X_pixels"):
        clf.predict(np.zeros((3, 14, 2)))


def test_the_tracker_takes_empty_frames_and_people_without_joints():
    tr = SkeletonTracker()
    assert len(tr.update(np.zeros((0, 15, 3)))) == 0  # an empty frame
    ids = tr.update(np.full((2, 15, 3), np.nan))  # two detections with no usable joint
    assert list(ids) == [-1, -1]
    a = np.random.default_rng(0).normal(size=(1, 15, 3)) + [0.0, 0.0, 3.0]
    first = tr.update(a)
    assert tr.update(a + 0.01)[0] == first[0]  # tracking resumes after the empty frames
