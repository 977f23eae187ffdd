"""The forecasting DataModule: sources, splits, layouts and its errors."""

from pathlib import Path

import numpy as np
import pytest

from hriml.data.datamodule import ForecastDataModule
from hriml.models.pose_forecaster import PoseForecaster

DATA = Path(__file__).resolve().parent / "data"
SMALL = dict(n_subjects=4, sequences_per_subject=1, duration_s=12.0, val_subjects=["S03"], test_subjects=["S04"])


@pytest.mark.parametrize("layout,joints", [("INHARD17", 17), ("UPPER8", 8)])
def test_synthetic_windows_have_the_seed_shape(layout, joints):
    dm = ForecastDataModule(layout=layout, synthetic=SMALL)
    dm.setup()
    past, future = dm.dataset("train")[0]
    assert past.shape == (30, joints, 3) and future.shape == (15, joints, 3)  # 2 s in, 1 s out at 15 FPS
    subjects = {k: {s.subject for s in v} for k, v in dm.splits.items()}
    assert subjects == {"train": {"S01", "S02"}, "val": {"S03"}, "test": {"S04"}}
    assert all(s.fps == 15.0 for v in dm.splits.values() for s in v)


def test_isotropic_scale_is_one_value_for_all_axes():
    dm = ForecastDataModule(synthetic=SMALL)
    dm.setup()
    from torch import nn

    fc = PoseForecaster(nn.Identity(), "INHARD17")
    iso = dm.axis_scale(lambda p: fc.to_body(p))
    per_axis = dm.axis_scale(lambda p: fc.to_body(p), isotropic=False)
    assert np.allclose(iso, iso[0]) and not np.allclose(per_axis, per_axis[0])
    assert 0.05 < iso[0] < 1.0  # metres: a body's extent


def test_bvh_file_shorter_than_a_window_names_the_file():
    dm = ForecastDataModule(source="bvh", paths=[str(DATA / "cmu_cc_005_12.bvh")])
    with pytest.raises(ValueError, match=r"cmu_cc_005_12\.bvh.*no complete window of 30\+15 frames"):
        dm.dataset("test")


def test_bvh_files_are_test_data_and_missing_paths_are_named(tmp_path):
    dm = ForecastDataModule(source="bvh", paths=[str(DATA / "cmu_01_01.bvh")], layout="UPPER8")
    assert len(dm.dataset("test")) > 0 and dm.prepare_splits()["train"] == []
    with pytest.raises(FileNotFoundError, match="nope.bvh does not exist"):
        ForecastDataModule(source="bvh", paths=[str(tmp_path / "nope.bvh")]).setup()
    with pytest.raises(ValueError, match="data.source='kinect'"):
        ForecastDataModule(source="kinect").setup()
