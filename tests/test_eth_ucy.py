"""ETH / UCY reader and resampling (hriml.data.eth_ucy): trimmed real files (tests/data/pedestrians), closed-form
trajectories, bad input."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from hriml.data.eth_ucy import (
    INTERPOLATIONS,
    PedestrianRecording,
    Trajectory,
    holdout_errors,
    read_eth_ucy,
    resample_trajectory,
)

DATA = Path(__file__).parent / "data" / "pedestrians"
ETH = DATA / "eth_biwi_eth_1380-1679.txt"
HOTEL = DATA / "eth_biwi_hotel_4418-4717.txt"
ZARA = DATA / "ucy_zara01_2421-2720.txt"
STUDENTS = DATA / "ucy_students001_7people.txt"
SIX_COLUMNS = (ETH, HOTEL, ZARA)


def _raw(path):
    return np.loadtxt(path)


@pytest.mark.parametrize("path, step", [(ETH, 6), (HOTEL, 10), (ZARA, 10), (STUDENTS, 10)])
def test_times_follow_the_frame_numbers(path, step):
    raw = _raw(path)
    rec = read_eth_ucy(path)
    assert rec.frame_step == step and rec.first_frame == raw[:, 0].min()
    for pid, tr in rec.trajectories.items():
        rows = raw[raw[:, 1] == pid]
        np.testing.assert_array_equal(tr.frames, rows[:, 0])
        np.testing.assert_allclose(tr.t, (rows[:, 0] - raw[:, 0].min()) / step * 0.4, rtol=0, atol=1e-12)
        np.testing.assert_array_equal(tr.xy, rows[:, 2:4])


@pytest.mark.parametrize("path", SIX_COLUMNS)
def test_the_files_own_velocities_confirm_the_time_base(path):
    # the recordings' vx, vy are finite differences over 0.4 s: the speeds our times give must equal theirs
    rec = read_eth_ucy(path)
    ratios = []
    for tr in rec.trajectories.values():
        step_speed = np.linalg.norm(np.diff(tr.xy, axis=0), axis=1) / np.diff(tr.t)
        file_speed = np.linalg.norm(tr.velocity[:-1], axis=1)
        ok = file_speed > 0.3
        ratios.append(step_speed[ok] / file_speed[ok])
    assert np.median(np.concatenate(ratios)) == pytest.approx(1.0, abs=0.02)


def test_layouts_and_float_formatted_ids():
    students = read_eth_ucy(STUDENTS)
    assert students.layout == ("frame", "id", "x", "y")
    assert sorted(students.trajectories) == [161, 162, 163, 237, 238, 256, 343]
    assert all(tr.velocity is None for tr in students.trajectories.values())
    assert students.scene == "ucy_students001_7people"
    zara = read_eth_ucy(ZARA)
    assert zara.layout == ("frame", "id", "x", "y", "vx", "vy")
    assert all(tr.velocity.shape == tr.xy.shape for tr in zara.trajectories.values())


def test_a_one_sample_person_is_dropped_and_reported():
    rec = read_eth_ucy(HOTEL)
    assert 314 not in rec.trajectories and (_raw(HOTEL)[:, 1] == 314).sum() == 1
    assert rec.repairs == [f"{HOTEL}:150: person 314 has a single sample; dropped"]


def test_line_numbers_point_into_the_file():
    rec = read_eth_ucy(ETH)
    lines = ETH.read_text().splitlines()
    tr = rec.trajectories[70]
    for line, frame in zip(tr.lines.tolist(), tr.frames.tolist()):
        fields = lines[line - 1].split()
        assert float(fields[0]) == frame and float(fields[1]) == 70


# ---------------------------------------------------------------------------------------------------------
# Bad input
# ---------------------------------------------------------------------------------------------------------

GOOD = "0 1 0.0 0.0\n10 1 0.5 0.0\n0 2 3.0 1.0\n10 2 2.5 1.0\n"


@pytest.mark.parametrize("text, line, match", [
    ("0 1 0.0 0.0\n10 1 0.5\n", 2, "expected 4 columns like the first row"),
    ("0 1 0.0\n", 1, "expected 4 columns .* or 6"),
    ("0 1 0.0 0.0\n10 1 abc 0.0\n", 2, "column 'x' is not a number: 'abc'"),
    ("0 1 0.0 0.0\n10 1 nan 0.0\n", 2, "column 'x' is not finite"),
    ("0 1 0.0 0.0\n10 1.5 0.5 0.0\n", 2, "column 'id' must be a whole number"),
    ("0 1 0.0 0.0\n10 1 0.5 0.0\n10 1 0.6 0.0\n", 3, "person 1 at frame 10 repeats frame 10 of line 2"),
    ("0 1 0.0 0.0\n20 1 0.5 0.0\n10 1 0.6 0.0\n", 3, "person 1 at frame 10 goes back before frame 20 of line 2"),
])
def test_bad_rows_name_the_file_and_line(tmp_path, text, line, match):
    f = tmp_path / "bad.txt"
    f.write_text(text)
    with pytest.raises(ValueError, match=f"{f}:{line}: .*{match}"):
        read_eth_ucy(f)


def test_bad_files_and_arguments(tmp_path):
    f = tmp_path / "x.txt"
    with pytest.raises(ValueError, match="not a readable text file"):
        read_eth_ucy(f)
    f.write_text("# only a comment\n\n")
    with pytest.raises(ValueError, match="no data rows"):
        read_eth_ucy(f)
    f.write_text("0 1 0 0\n0 2 1 1\n")
    with pytest.raises(ValueError, match="no person has two samples"):
        read_eth_ucy(f)
    f.write_text(GOOD)
    with pytest.raises(ValueError, match=r"x.txt:2: frame 10 is 10 frames after .* frame_step=4"):
        read_eth_ucy(f, frame_step=4)
    with pytest.raises(ValueError, match="frame_step must be a whole number"):
        read_eth_ucy(f, frame_step=0)
    with pytest.raises(ValueError, match="annotation_rate_hz must be a finite number > 0"):
        read_eth_ucy(f, annotation_rate_hz=0)


def test_explicit_frame_step_and_comments(tmp_path):
    f = tmp_path / "ok.txt"
    f.write_text("# frame id x y\n" + GOOD)
    rec = read_eth_ucy(f, frame_step=5)  # 5 divides 10: each step of 10 frames is two annotation periods
    np.testing.assert_allclose(rec.trajectories[1].t, [0.0, 0.8])
    np.testing.assert_array_equal(rec.trajectories[2].lines, [4, 5])


# ---------------------------------------------------------------------------------------------------------
# Resampling
# ---------------------------------------------------------------------------------------------------------


def _tr(t, xy, person=1):
    return Trajectory(person=person, t=np.asarray(t, float), xy=np.asarray(xy, float))


@pytest.mark.parametrize("method", INTERPOLATIONS)
def test_a_straight_walk_is_reproduced_exactly(method):
    t = np.arange(8) * 0.4
    xy = np.column_stack([1.0 + 1.3 * t, -2.0 + 0.4 * t])
    r = resample_trajectory(_tr(t, xy), 10.0, method)
    np.testing.assert_allclose(r.t, np.arange(29) / 10.0, atol=1e-12)
    np.testing.assert_allclose(r.xy, np.column_stack([1.0 + 1.3 * r.t, -2.0 + 0.4 * r.t]), atol=1e-12)
    np.testing.assert_allclose(r.velocity, np.tile([1.3, 0.4], (len(r), 1)), atol=1e-9)


def test_pchip_keeps_a_still_person_exactly_still():
    t = np.arange(9) * 0.4
    xy = np.array([[0, 0], [0.5, 0.1], [1.0, 0.3], [1.2, 0.35], [1.2, 0.35], [1.2, 0.35], [1.5, 0.2], [2.0, 0.0],
                   [2.5, -0.1]])
    r = resample_trajectory(_tr(t, xy), 25.0)
    still = (r.t >= 1.2 - 1e-9) & (r.t <= 2.0 + 1e-9)
    assert still.sum() == 21
    assert (r.xy[still] == [1.2, 0.35]).all() and (r.velocity[still] == 0).all()
    cubic = resample_trajectory(_tr(t, xy), 25.0, "cubic")
    assert (cubic.xy[still] != [1.2, 0.35]).any()  # a spline wobbles there


def test_held_out_points_on_a_circle():
    # constant speed on a circle of radius R, 0.4 s apart; every other sample held out, so the linear
    # prediction is the chord midpoint of a 0.8 s arc: error R (1 - cos(w 0.4)) exactly
    R, w = 3.0, 0.5
    t = np.arange(21) * 0.4
    xy = R * np.column_stack([np.cos(w * t), np.sin(w * t)])
    rec = PedestrianRecording(path="circle", scene="circle", layout=("frame", "id", "x", "y"), frame_step=1,
                              first_frame=0, annotation_rate_hz=2.5, trajectories={1: _tr(t, xy)})
    np.testing.assert_allclose(holdout_errors(rec, "linear"), R * (1 - np.cos(w * 0.4)), rtol=1e-9)
    assert holdout_errors(rec, "linear").size == 10
    for method in ("pchip", "cubic", "makima"):
        assert holdout_errors(rec, method).mean() < 0.5 * R * (1 - np.cos(w * 0.4))


@pytest.mark.parametrize("path", (ETH, HOTEL, ZARA, STUDENTS))
def test_resampling_passes_through_the_annotations(path):
    # 15 Hz: the grid k / 15 s holds every annotation time, 0.4 s apart, also those off by 1/6 of a step (ETH)
    rec = read_eth_ucy(path)
    for tr in rec.resampled(15.0).values():
        orig = rec.trajectories[tr.person]
        assert np.allclose(tr.t * 15.0, np.round(tr.t * 15.0), atol=1e-9)
        assert tr.t[0] == pytest.approx(orig.t[0]) and tr.t[-1] == pytest.approx(orig.t[-1])
        at = np.round(orig.t * 15.0).astype(int) - int(round(tr.t[0] * 15.0))
        np.testing.assert_allclose(tr.xy[at], orig.xy, atol=1e-9)


@pytest.mark.parametrize("path", (ETH, HOTEL, ZARA, STUDENTS))
def test_held_out_error_on_real_people_beats_holding_the_last_sample(path):
    rec = read_eth_ucy(path)
    err = holdout_errors(rec)
    hold = []
    for tr in rec.trajectories.values():
        if len(tr) >= 5:
            held = np.arange(1, len(tr) - 1, 2)
            hold.append(np.linalg.norm(tr.xy[held] - tr.xy[held - 1], axis=1))
    assert err.size == np.concatenate(hold).size > 20
    assert err.mean() < 0.5 * np.concatenate(hold).mean()


def test_gaps_longer_than_max_gap_are_left_out():
    t = np.array([0.0, 0.4, 0.8, 2.8, 3.2])
    xy = np.column_stack([t, np.zeros(5)])
    r = resample_trajectory(_tr(t, xy), 5.0)
    np.testing.assert_allclose(r.t, [0.0, 0.2, 0.4, 0.6, 0.8, 2.8, 3.0, 3.2], atol=1e-12)
    assert len(resample_trajectory(_tr(t, xy), 5.0, max_gap_s=2.5)) == 17


def test_resample_bad_arguments():
    tr = _tr([0.0, 0.4], [[0, 0], [1, 0]])
    with pytest.raises(ValueError, match="rate_hz must be a finite number > 0"):
        resample_trajectory(tr, 0.0)
    with pytest.raises(ValueError, match="method must be one of"):
        resample_trajectory(tr, 10.0, "spline")
    with pytest.raises(ValueError, match="at least 2 samples"):
        resample_trajectory(_tr([0.0], [[0, 0]]), 10.0)
