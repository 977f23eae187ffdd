"""Hostile motion data (issue 13): wrong units, lying headers, huge timestamp jumps, nan/inf values.

Nothing may load silently wrong, and nothing may allocate more than the input implies.
"""

from __future__ import annotations

import inspect
import logging
import tracemalloc
from pathlib import Path

import numpy as np
import pytest
from omegaconf import OmegaConf

from hriml.data.bvh import load_bvh
from hriml.data.csv_loader import load_csv, load_csv_segments
from hriml.data.datamodule import ForecastDataModule
from hriml.data.sequence import MotionSequence, resample
from hriml.data.windows import DROP_REASONS, WindowDataset
from hriml.skeleton import UPPER8

DATA = Path(__file__).parent / "data"
CMU = DATA / "cmu_01_01.bvh"
CONF = Path(__file__).resolve().parents[1] / "src" / "hriml" / "conf" / "data"
COLS = [f"{j}_{a}" for j in UPPER8.joints for a in "xyz"]
PEAK_BYTES = 200 * 2**20  # no case may come near the gigabytes a wrong size would allocate

# a standing adult's upper body (metres, world frame z up): bones of 0.2-0.3 m
_BODY = {
    "neck": (0.0, 0.0, 1.50), "head": (0.0, 0.0, 1.70),
    "r_shoulder": (-0.20, 0.0, 1.45), "r_elbow": (-0.22, 0.0, 1.15), "r_wrist": (-0.22, 0.05, 0.90),
    "l_shoulder": (0.20, 0.0, 1.45), "l_elbow": (0.22, 0.0, 1.15), "l_wrist": (0.22, 0.05, 0.90),
}


def human_poses(n: int) -> np.ndarray:
    """``(n, 8, 3)`` UPPER8 poses in metres: the body above, swaying 5 cm."""
    base = np.array([_BODY[j] for j in UPPER8.joints])
    sway = 0.05 * np.sin(np.arange(n) / 7.0)[:, None, None] * np.array([1.0, 0.5, 0.0])
    return base[None] + sway


def write_csv(path: Path, t, poses) -> Path:
    values = np.asarray(poses).reshape(len(t), -1)
    lines = [",".join(["timestamp"] + COLS)]
    lines += [",".join([repr(float(ti))] + [repr(float(v)) for v in row]) for ti, row in zip(t, values)]
    path.write_text("\n".join(lines) + "\n")
    return path


def peak_of(fn):
    """``(result or raised exception, peak traced bytes)`` of ``fn()``."""
    tracemalloc.start()
    try:
        try:
            out = fn()
        except Exception as e:  # noqa: BLE001 - the caller checks what it was
            out = e
        return out, tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()


# ------------------------------------------------------------------------------------------- CSV units


def test_millisecond_timestamps_are_refused_naming_time_units_and_load_with_it(tmp_path):
    n = 60
    path = write_csv(tmp_path / "ms.csv", np.arange(n) * (1000.0 / 15), human_poses(n))
    with pytest.raises(ValueError, match=r"ms\.csv: .*0\.015 Hz.*outside the 1-1000 Hz.*time_units='ms'"):
        load_csv(path)
    seq = load_csv(path, time_units="ms")
    assert seq.fps == 15.0 and len(seq) == n and seq.meta["time_units"] == "ms"
    np.testing.assert_allclose(seq.poses, human_poses(n), atol=1e-6)


@pytest.mark.parametrize("unit,per_s", [("us", 1e6), ("ns", 1e9)])
def test_micro_and_nanosecond_timestamps(tmp_path, unit, per_s):
    n = 30
    path = write_csv(tmp_path / f"{unit}.csv", 1.7e9 * (per_s / 1e9) + np.arange(n) * (per_s / 30), human_poses(n))
    with pytest.raises(ValueError, match=rf"time_units='{unit}'"):
        load_csv(path)
    assert load_csv(path, time_units=unit).fps == pytest.approx(30.0, rel=1e-6)


def test_millimetre_coordinates_are_refused_suggesting_units_and_load_with_it(tmp_path):
    n = 30
    path = write_csv(tmp_path / "mm.csv", np.arange(n) / 15, human_poses(n) * 1000.0)
    with pytest.raises(ValueError, match=r"mm\.csv: with units='m' the median bone length .* is 2\d\d m.*units='mm'"):
        load_csv(path)
    seq = load_csv(path, units="mm")
    np.testing.assert_allclose(seq.poses, human_poses(n), atol=1e-6)
    with pytest.raises(ValueError, match=r"units='cm'"):  # centimetres read as metres: 25 m bones
        load_csv(write_csv(tmp_path / "cm.csv", np.arange(n) / 15, human_poses(n) * 100.0))
    with pytest.raises(ValueError, match=r"0\.000\d+ m.*units='m'"):  # metres read as millimetres
        load_csv(write_csv(tmp_path / "m.csv", np.arange(n) / 15, human_poses(n)), units="mm")
    assert len(load_csv(path, check_units=False)) == n  # the way out for a non-human skeleton
    with pytest.raises(ValueError, match=r"units='mm'"):  # millimetres declared as centimetres: 2.5 m bones
        load_csv(path, units="cm")
    with pytest.raises(ValueError, match=r"units='cm'"):  # centimetres declared as millimetres: 2.5 cm bones
        load_csv(write_csv(tmp_path / "cm.csv", np.arange(n) / 15, human_poses(n) * 100.0), units="mm")
    child = human_poses(n) * 0.55  # a small child's body (bones ~0.13 m) loads as it is
    assert len(load_csv(write_csv(tmp_path / "child.csv", np.arange(n) / 15, child))) == n


# --------------------------------------------------------------------------------- CSV timestamp jumps


def _jump_table(tmp_path) -> Path:
    """60 samples at 15 Hz, a +1e6 s jump, 60 more."""
    t = np.concatenate([np.arange(60) / 15, 1e6 + np.arange(60) / 15])
    return write_csv(tmp_path / "jump.csv", t, human_poses(120))


def test_a_huge_timestamp_jump_splits_into_segments_without_a_huge_allocation(tmp_path):
    path = _jump_table(tmp_path)
    segs, peak = peak_of(lambda: load_csv_segments(path))
    assert peak < PEAK_BYTES
    assert [len(s) for s in segs] == [60, 60] and all(s.fps == 15.0 for s in segs)
    assert [s.meta["segment"] for s in segs] == [0, 1] and segs[1].meta["t0"] == pytest.approx(1e6)
    np.testing.assert_allclose(segs[1].poses, human_poses(120)[60:], atol=1e-6)


def test_a_huge_timestamp_jump_is_a_clear_error_for_one_sequence(tmp_path):
    path = _jump_table(tmp_path)
    err, peak = peak_of(lambda: load_csv(path))
    assert peak < PEAK_BYTES
    assert isinstance(err, ValueError)
    assert "jump.csv" in str(err) and "max_gap_s=1 s" in str(err) and "data rows 60 and 61" in str(err)
    assert "load_csv_segments" in str(err)
    # without splitting, the output size is refused before it is allocated
    err, peak = peak_of(lambda: load_csv(path, max_gap_s=None))
    assert peak < PEAK_BYTES
    assert isinstance(err, ValueError) and "jump.csv" in str(err) and "frames" in str(err)
    assert "1.5e+07" in str(err) and "more than the 100 per input frame" in str(err)


def test_an_explicit_fps_far_above_the_sample_rate_is_refused(tmp_path):
    path = write_csv(tmp_path / "slow.csv", np.arange(30) / 15, human_poses(30))
    err, peak = peak_of(lambda: load_csv(path, fps=1e7))
    assert peak < PEAK_BYTES and isinstance(err, ValueError) and "slow.csv" in str(err)


def test_datamodule_passes_units_and_time_units_and_windows_never_span_a_gap(tmp_path):
    t_ms = np.concatenate([np.arange(60), 1e9 + np.arange(60)]) * (1000.0 / 15)  # a jump of ~2 years
    write_csv(tmp_path / "rec.csv", t_ms, human_poses(120) * 1000.0)
    dm = ForecastDataModule(source="csv", paths=[str(tmp_path)], layout="UPPER8", units="mm", time_units="ms")
    ds, peak = peak_of(lambda: dm.dataset("test"))
    assert peak < PEAK_BYTES
    assert [len(s) for s in dm.splits["test"]] == [60, 60]
    assert len(ds) == 2 * 4 and ds.n_skipped == 0  # starts 0, 5, 10, 15 in each 60-frame segment
    for i in range(len(ds)):
        past, future = ds[i]
        assert float(past.abs().max()) < 2.0  # metres
    with pytest.raises(ValueError, match=r"rec\.csv.*time_units='ms'"):
        ForecastDataModule(source="csv", paths=[str(tmp_path)], layout="UPPER8", units="mm").setup()


def test_csv_and_bvh_configs_name_only_datamodule_arguments():
    params = set(inspect.signature(ForecastDataModule).parameters)
    for name in ("csv", "bvh"):
        cfg = OmegaConf.to_container(OmegaConf.load(CONF / f"{name}.yaml"))
        assert set(cfg) - {"_target_"} <= params, name
    csv = OmegaConf.load(CONF / "csv.yaml")
    assert csv.units == "m" and csv.time_units == "s" and csv.max_gap_s == 1.0 and csv.check_units is True


# ------------------------------------------------------------------------------------------------- BVH


def _cmu_lines() -> tuple[list[str], int]:
    lines = CMU.read_text().splitlines()
    return lines, lines.index("MOTION")


def test_bvh_nan_and_inf_values_are_missing_joints_and_counted(tmp_path, caplog):
    lines, m = _cmu_lines()
    first = m + 3
    for frame, channel, text in [(3, 5, "nan"), (10, 0, "inf"), (10, 7, "-inf"), (20, 5, "NaN")]:
        v = lines[first + frame].split()
        v[channel] = text
        lines[first + frame] = " ".join(v)
    path = tmp_path / "nan.bvh"
    path.write_text("\n".join(lines) + "\n")
    with caplog.at_level(logging.WARNING, logger="hriml.data.bvh"):
        seq = load_bvh(path)
    warned = [r.getMessage() for r in caplog.records if "nan.bvh" in r.getMessage()]
    assert len(warned) == 1
    assert "3 of 600 frames hold nan/inf" in warned[0] and "frame 3, channel 'Hips Xrotation'" in warned[0]
    assert "3 frame(s) of the UPPER8 poses miss a joint" in warned[0]
    assert seq.meta["non_finite_frames"] == 3
    bad = [3, 10, 20]
    assert np.isnan(seq.poses[bad]).all() and (seq.confidence[bad] == 0).all()
    good = np.setdiff1d(np.arange(600), bad)
    assert np.isfinite(seq.poses[good]).all() and (seq.confidence[good] == 1).all()


def test_bvh_header_claiming_a_billion_frames_is_refused_before_allocation(tmp_path):
    lines, m = _cmu_lines()
    lines[m + 1] = "Frames: 1000000000"
    path = tmp_path / "liar.bvh"
    path.write_text("\n".join(lines[: m + 6]) + "\n")  # 3 frame lines
    err, peak = peak_of(lambda: load_bvh(path))
    assert peak < PEAK_BYTES
    assert isinstance(err, ValueError) and "liar.bvh" in str(err)
    assert "Frames: 1000000000" in str(err) and "3 frame lines" in str(err)


@pytest.mark.parametrize("frame_time", ["1e-12", "1e6"])
def test_bvh_frame_time_outside_a_recordings_rate_is_refused(tmp_path, frame_time):
    lines, m = _cmu_lines()
    lines[m + 1], lines[m + 2] = "Frames: 3", f"Frame Time: {frame_time}"
    path = tmp_path / "rate.bvh"
    path.write_text("\n".join(lines[: m + 6]) + "\n")
    err, peak = peak_of(lambda: load_bvh(path, fps=15))
    assert peak < PEAK_BYTES
    assert isinstance(err, ValueError), err
    assert "rate.bvh" in str(err) and f"Frame Time: {float(frame_time):g}" in str(err) and "1-1000 FPS" in str(err)
    # with the check off, resampling 3 frames 1e6 s apart to 15 FPS (45 M frames) is still refused up front
    if frame_time == "1e6":
        err, peak = peak_of(lambda: load_bvh(path, fps=15, check_units=False))
        assert peak < PEAK_BYTES and isinstance(err, ValueError) and "rate.bvh" in str(err)


def test_resample_refuses_an_output_the_input_does_not_imply():
    seq = MotionSequence(human_poses(3), fps=1e-6, layout="UPPER8", source="slow")
    err, peak = peak_of(lambda: resample(seq, 15.0))
    assert peak < PEAK_BYTES
    assert isinstance(err, ValueError) and "'slow'" in str(err) and "3 frames at 1e-06 FPS" in str(err)


# --------------------------------------------------------------------------------------------- windows


def test_window_dataset_counts_what_it_drops_and_says_so(caplog):
    poses = human_poses(80).astype(np.float32)
    poses[50:55, UPPER8.index("r_wrist")] = np.nan  # a stretch of 5 frames without the right wrist
    short = MotionSequence(human_poses(20), 15.0, "UPPER8")
    seqs = [MotionSequence(poses, 15.0, "UPPER8"), short]
    with caplog.at_level(logging.WARNING, logger="hriml.data.windows"):
        ds = WindowDataset(seqs, 30, 15, name="test split of nan.csv")
    # 36 candidate starts (0..35); frames 50-54 lie in the past of starts 21..35, in the future only of 6..20
    assert ds.dropped == {"missing past joints": 15, "missing future joints": 15}
    assert tuple(ds.dropped) == DROP_REASONS
    assert ds.n_skipped == 30 and ds.n_candidates == 36 and len(ds) == 6 and ds.n_short == 1
    msgs = [r.getMessage() for r in caplog.records if r.name == "hriml.data.windows"]
    assert len(msgs) == 1
    assert msgs[0].startswith("test split of nan.csv: 6 of 36 windows of 30+15 frames kept")
    assert "15 dropped for missing past joints, 15 dropped for missing future joints" in msgs[0]
    assert "1 sequence(s) shorter than a window" in msgs[0]


def test_window_dataset_is_quiet_when_nothing_is_dropped(caplog):
    with caplog.at_level(logging.WARNING, logger="hriml.data.windows"):
        ds = WindowDataset([MotionSequence(human_poses(50), 15.0, "UPPER8")], 30, 15)
    assert ds.dropped == dict.fromkeys(DROP_REASONS, 0) and ds.n_short == 0
    assert not [r for r in caplog.records if r.name == "hriml.data.windows"]
