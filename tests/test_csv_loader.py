"""CSV joint tables: round trip, resampling of uneven timestamps, missing values, errors."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest

from hriml.data.csv_loader import load_csv, save_csv
from hriml.data.sequence import MotionSequence
from hriml.skeleton import INHARD17, UPPER8

COLS = [f"{j}_{a}" for j in UPPER8.joints for a in "xyz"]


def write_table(path: Path, t, values, columns=None, time_column="timestamp", cells=None) -> Path:
    """A CSV with ``time_column`` and ``columns`` (default: UPPER8's); ``values`` (N, len(columns)), NaN ->
    empty cell; ``cells`` {(row, column): text} overrides single cells."""
    columns = COLS if columns is None else columns
    lines = [",".join([time_column] + columns)]
    for i, (ti, row) in enumerate(zip(t, values)):
        out = [repr(float(ti))] + ["" if np.isnan(v) else repr(float(v)) for v in row]
        for (r, c), text in (cells or {}).items():
            if r == i:
                out[([time_column] + columns).index(c)] = text
        lines.append(",".join(out))
    path.write_text("\n".join(lines) + "\n")
    return path


def random_poses(rng, n, layout=UPPER8):
    """Random joints 0.15 m (SD) about a point 1 m up: bones of human size (~0.35 m), as the unit check expects."""
    return rng.normal(0, 0.15, (n, layout.n_joints, 3)).astype(np.float32) + np.float32(1.0)


def test_round_trip(tmp_path):
    rng = np.random.default_rng(0)
    poses = random_poses(rng, 50)
    poses[3, 2] = np.nan
    poses[10:12, 7] = np.nan
    seq = MotionSequence(poses, fps=30.0, layout="UPPER8", meta={"t0": 12.5})
    path = save_csv(seq, tmp_path / "out" / "motion.csv")
    back = load_csv(path)
    assert back.fps == pytest.approx(30.0, rel=1e-9) and len(back) == 50 and back.layout == "UPPER8"
    np.testing.assert_array_equal(back.poses, seq.poses)  # exact, NaN included
    np.testing.assert_array_equal(back.confidence, seq.confidence)
    assert back.confidence[3, 2] == 0 and back.confidence[10, 7] == 0 and back.confidence[0, 0] == 1
    assert back.meta["t0"] == pytest.approx(12.5) and not back.meta["resampled"]
    header = path.read_text().splitlines()[0].split(",")
    assert header == ["timestamp"] + COLS


def test_round_trip_with_confidence_and_other_layout(tmp_path):
    rng = np.random.default_rng(1)
    poses = random_poses(rng, 20, INHARD17)
    conf = rng.uniform(0.2, 1.0, (20, INHARD17.n_joints)).astype(np.float32)
    seq = MotionSequence(poses, fps=120.0, layout="INHARD17", confidence=conf)
    back = load_csv(save_csv(seq, tmp_path / "m.csv", with_confidence=True), layout="INHARD17")
    np.testing.assert_array_equal(back.poses, poses)
    np.testing.assert_allclose(back.confidence, conf, rtol=1e-6)


def test_save_is_atomic(tmp_path, monkeypatch):
    rng = np.random.default_rng(2)
    path = tmp_path / "m.csv"
    path.write_text("precious\n")
    seq = MotionSequence(random_poses(rng, 5), fps=10.0, layout="UPPER8")

    def boom(src, dst):
        raise OSError("disk full")

    monkeypatch.setattr(os, "replace", boom)
    with pytest.raises(OSError, match="disk full"):
        save_csv(seq, path)
    assert path.read_text() == "precious\n"  # the old file is untouched
    assert sorted(p.name for p in tmp_path.iterdir()) == ["m.csv"]  # and no temporary file is left
    monkeypatch.undo()
    save_csv(seq, path)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["m.csv"]
    assert len(load_csv(path)) == 5


def test_uneven_timestamps_resampled_like_np_interp(tmp_path):
    rng = np.random.default_rng(3)
    n = 40
    t = 5.0 + np.cumsum(rng.uniform(0.05, 0.15, n))  # ~10 Hz with jitter
    values = rng.normal(size=(n, len(COLS)))
    path = write_table(tmp_path / "jitter.csv", t, values)
    seq = load_csv(path, fps=20.0, check_units=False)  # abstract values: the interpolation arithmetic only
    grid = t[0] + np.arange(int(np.floor((t[-1] - t[0]) * 20.0)) + 1) / 20.0
    assert seq.fps == 20.0 and len(seq) == len(grid) and grid[-1] <= t[-1]
    expected = np.stack([np.interp(grid, t, values[:, c]) for c in range(len(COLS))], axis=1)
    np.testing.assert_allclose(seq.poses.reshape(len(grid), -1), expected, atol=1e-6)
    assert seq.meta["resampled"] and seq.meta["t0"] == pytest.approx(t[0])


def test_default_rate_is_the_median_rate(tmp_path):
    t = np.array([0.0, 0.1, 0.2, 0.35, 0.4, 0.5, 0.6])  # median step 0.1 s
    values = np.arange(len(t) * len(COLS), dtype=float).reshape(len(t), -1)
    seq = load_csv(write_table(tmp_path / "m.csv", t, values), check_units=False)  # abstract values
    assert seq.fps == pytest.approx(10.0) and len(seq) == 7
    # the frame at 0.3 s lies between the samples at 0.2 and 0.35: two thirds of the way
    np.testing.assert_allclose(seq.poses.reshape(7, -1)[3], values[2] + (values[3] - values[2]) * (0.1 / 0.15),
                               rtol=1e-6)


def test_units(tmp_path):
    t = np.arange(3) / 10
    values = np.full((3, len(COLS)), 150.0)
    seq = load_csv(write_table(tmp_path / "cm.csv", t, values), units="cm")
    np.testing.assert_allclose(seq.poses, 1.5)
    seq = load_csv(write_table(tmp_path / "mm.csv", t, values), units="mm")
    np.testing.assert_allclose(seq.poses, 0.15)


def test_empty_cells_are_nan_with_zero_confidence(tmp_path):
    n = 10
    t = np.arange(n) / 10
    values = np.ones((n, len(COLS)))
    values[4, COLS.index("r_wrist_y")] = np.nan  # one coordinate missing: the whole joint is missing
    seq = load_csv(write_table(tmp_path / "gap.csv", t, values))
    w = UPPER8.index("r_wrist")
    assert np.isnan(seq.poses[4, w]).all() and seq.confidence[4, w] == 0
    assert np.isfinite(seq.poses[[3, 5], w]).all() and (seq.confidence[[3, 5], w] == 1).all()
    assert (seq.confidence[:, UPPER8.index("head")] == 1).all()


def test_resampling_never_bridges_a_gap(tmp_path):
    t = np.array([0.0, 0.1, 0.2, 0.3, 0.4, 0.5])
    values = np.tile(t[:, None], (1, len(COLS)))
    values[2, COLS.index("head_x")] = np.nan
    seq = load_csv(write_table(tmp_path / "gap.csv", t, values), fps=20.0)  # frames every 0.05 s
    h = UPPER8.index("head")
    missing = np.flatnonzero(seq.confidence[:, h] == 0)
    # frames at 0.15, 0.20, 0.25 s touch the missing sample at 0.2 s; 0.1 and 0.3 s fall on good samples
    np.testing.assert_array_equal(missing, [3, 4, 5])
    assert np.isnan(seq.poses[missing, h]).all()
    np.testing.assert_allclose(seq.poses[[2, 6], h, 0], [0.1, 0.3], atol=1e-6)
    np.testing.assert_allclose(seq.poses[:, UPPER8.index("neck"), 0], np.arange(11) * 0.05, atol=1e-6)


# ---------------------------------------------------------------------------------------------- errors


def test_missing_file(tmp_path):
    with pytest.raises(FileNotFoundError, match="none.csv"):
        load_csv(tmp_path / "none.csv")


def test_missing_column_is_named(tmp_path):
    t = np.arange(3) / 10
    cols = [c for c in COLS if c != "l_elbow_z"]
    path = write_table(tmp_path / "m.csv", t, np.zeros((3, len(cols))), columns=cols)
    with pytest.raises(ValueError, match=r"m\.csv: missing column\(s\) \['l_elbow_z'\]"):
        load_csv(path)
    path = write_table(tmp_path / "t.csv", t, np.zeros((3, len(COLS))), time_column="time")
    with pytest.raises(ValueError, match=r"t\.csv: missing column\(s\) \['timestamp'\]"):
        load_csv(path)
    assert len(load_csv(path, time_column="time")) == 3


@pytest.mark.parametrize("t", [[0.0, 0.1, 0.1, 0.2], [0.0, 0.2, 0.1, 0.3]])
def test_non_increasing_timestamps(tmp_path, t):
    path = write_table(tmp_path / "m.csv", t, np.zeros((4, len(COLS))))
    with pytest.raises(ValueError, match=r"m\.csv: timestamps must increase strictly: data row 3"):
        load_csv(path)


def test_missing_timestamp(tmp_path):
    path = write_table(tmp_path / "m.csv", [0.0, 0.1, 0.2], np.zeros((3, len(COLS))), cells={(1, "timestamp"): ""})
    with pytest.raises(ValueError, match=r"m\.csv: column 'timestamp', data row 2: missing"):
        load_csv(path)


def test_non_numeric_cell_is_named(tmp_path):
    path = write_table(tmp_path / "m.csv", [0.0, 0.1, 0.2], np.zeros((3, len(COLS))), cells={(2, "head_y"): "abc"})
    with pytest.raises(ValueError, match=r"m\.csv: column 'head_y', data row 3 \(file line 4\): 'abc' is not a number"):
        load_csv(path)


def test_empty_and_headless_files(tmp_path):
    empty = tmp_path / "empty.csv"
    empty.write_text("")
    with pytest.raises(ValueError, match=r"empty\.csv: empty file"):
        load_csv(empty)
    header_only = tmp_path / "header.csv"
    header_only.write_text(",".join(["timestamp"] + COLS) + "\n")
    with pytest.raises(ValueError, match=r"header\.csv: the table has a header but no rows"):
        load_csv(header_only)


def test_bad_arguments(tmp_path):
    path = write_table(tmp_path / "m.csv", [0.0, 0.1], np.zeros((2, len(COLS))))
    with pytest.raises(ValueError, match="units must be one of"):
        load_csv(path, units="furlong")
    with pytest.raises(ValueError, match="fps must be a positive"):
        load_csv(path, fps=-1)
    with pytest.raises(ValueError, match="unknown joint layout"):
        load_csv(path, layout="UPPER9")
    one = write_table(tmp_path / "one.csv", [0.0], np.zeros((1, len(COLS))))
    with pytest.raises(ValueError, match=r"one\.csv: one sample gives no frame rate"):
        load_csv(one)
    assert len(load_csv(one, fps=10)) == 1
