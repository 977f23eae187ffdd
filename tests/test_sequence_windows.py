"""MotionSequence, resampling, layout mapping and windowing."""

import numpy as np
import pytest

from hriml.data.sequence import MotionSequence, resample
from hriml.data.windows import WindowDataset, frames_for
from hriml.skeleton import INHARD17, UPPER8, convert_layout, get_layout


def _seq(n=120, fps=120.0, layout="UPPER8"):
    t = np.arange(n) / fps
    j = get_layout(layout).n_joints
    poses = np.zeros((n, j, 3), np.float32)
    poses[..., 0] = np.sin(t)[:, None] + np.arange(j)[None]
    poses[..., 2] = t[:, None]
    return MotionSequence(poses, fps=fps, layout=layout, source="test")


def test_resample_matches_linear_interpolation_and_frame_count():
    s = _seq(241, 120.0)  # 2 s
    r = resample(s, 15.0)
    assert len(r) == 31 and r.fps == 15.0
    t = np.arange(31) / 15.0
    np.testing.assert_allclose(r.poses[:, 3, 2], t, atol=1e-6)
    np.testing.assert_allclose(r.poses[:, 0, 0], np.interp(t, s.times, s.poses[:, 0, 0]), atol=1e-6)


def test_resample_keeps_missing_joints_missing():
    s = _seq(121)
    s.poses[56, 2] = np.nan  # output frame 7 (7/15 s) is input frame 56
    s = MotionSequence(s.poses, s.fps, s.layout)
    r = resample(s, 15.0)
    assert np.isnan(r.poses[7, 2]).all() and r.confidence[7, 2] == 0
    assert np.isnan(r.poses[:, 2]).any() and np.isfinite(r.poses[:, 1]).all()


def test_layout_mapping_by_name():
    x = np.random.default_rng(0).normal(size=(5, 17, 3)).astype(np.float32)
    y = convert_layout(x, "INHARD17", "UPPER8")
    for k, name in enumerate(UPPER8.joints):
        np.testing.assert_array_equal(y[:, k], x[:, INHARD17.index(name)])
    with pytest.raises(ValueError, match="lacks joints"):
        convert_layout(y, "UPPER8", "INHARD17")
    with pytest.raises(KeyError, match="unknown joint layout"):
        get_layout("COCO99")


def test_sequence_rejects_wrong_shape_and_rate():
    with pytest.raises(ValueError, match=r"expected shape \(T, 8, 3\)"):
        MotionSequence(np.zeros((10, 7, 3)), 15, "UPPER8", source="x.csv")
    with pytest.raises(ValueError, match="fps"):
        MotionSequence(np.zeros((10, 8, 3)), 0, "UPPER8")


def test_windows_count_and_content():
    s = _seq(50, 15.0)
    ds = WindowDataset([s], t_in=30, t_out=15, stride=1)
    assert len(ds) == 50 - 45 + 1
    past, fut = ds[3]
    np.testing.assert_array_equal(past.numpy(), s.poses[3:33])
    np.testing.assert_array_equal(fut.numpy(), s.poses[33:48])
    assert len(WindowDataset([s], 30, 15, stride=5)) == 2
    assert frames_for(2.0, 15) == 30 and frames_for(1.0, 15) == 15


def test_windows_skip_missing_frames_and_refuse_short_data():
    s = _seq(80, 15.0)
    s.poses[10, 1] = np.nan
    ds = WindowDataset([MotionSequence(s.poses, 15.0, "UPPER8")], 30, 15)
    assert ds.n_skipped == 11 and len(ds) == 80 - 45 + 1 - 11  # windows starting at 0..10 hold frame 10
    assert all(np.isfinite(ds[i][0].numpy()).all() and np.isfinite(ds[i][1].numpy()).all() for i in range(len(ds)))
    with pytest.raises(ValueError, match="no complete window of 30\\+15 frames"):
        WindowDataset([_seq(40, 15.0)], 30, 15, name="test split")
