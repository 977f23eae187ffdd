"""Trajectory stitching (seed 003 §II-D): grouping by id, ordering, one pose per timestamp, chunks that reassemble."""

import numpy as np
import pytest

from hriml.perception.trajectory_stitching import Chunk, TrajectoryStitcher, reassemble, validate_poses


def _walk(n, v=(1.0, 0.5), fps=10.0, start=(0.0, 0.0)):
    t = np.arange(n) / fps
    return t, np.asarray(start) + t[:, None] * np.asarray(v)


def test_validate_orders_and_keeps_the_pose_closest_to_its_neighbours():
    t, xy = _walk(5)
    # a second, wrong pose at t[2] (0.5 m off the line) and the poses shuffled
    tt = np.r_[t, t[2]]
    pp = np.vstack([xy, xy[2] + [0.0, 0.5]])
    order = np.array([3, 5, 0, 2, 4, 1])
    t_out, xy_out = validate_poses(tt[order], pp[order])
    np.testing.assert_array_equal(t_out, t)
    np.testing.assert_allclose(xy_out, xy)


def test_validate_first_and_last_timestamps_use_their_one_neighbour():
    t, xy = _walk(3)
    tt = np.r_[t, t[0], t[-1]]
    pp = np.vstack([xy, xy[0] + [1.0, 0.0], xy[-1] + [0.0, -1.0]])
    _, xy_out = validate_poses(tt, pp)
    np.testing.assert_allclose(xy_out, xy)


@pytest.mark.parametrize("chunk_size", [1, 4, 7, 100])
def test_chunks_reassemble_into_the_offline_trajectory(chunk_size):
    rng = np.random.default_rng(0)
    st = TrajectoryStitcher(chunk_size=chunk_size, timeout_s=1.0)
    tracks = {7: _walk(40, (1.0, 0.2)), "b": _walk(25, (-0.5, 0.8), start=(3.0, 1.0))}
    stream = []
    for tid, (t, xy) in tracks.items():
        for ti, p in zip(t, xy):
            stream.append((ti, tid, p + rng.normal(0, 0.01, 2)))
            if rng.random() < 0.3:  # a duplicate pose at the same timestamp, farther off
                stream.append((ti, tid, p + rng.normal(0, 0.3, 2)))
    stream.sort(key=lambda s: s[0])
    chunks: list[Chunk] = []
    for ti, tid, p in stream:
        chunks += st.add(tid, ti, p)
    chunks += st.end_all()
    assert all(c.xy.shape == (len(c.t), 2) for c in chunks)
    assert all(len(c.t) <= chunk_size for c in chunks)
    finals = [c for c in chunks if c.final]
    assert sorted(map(str, (c.track_id for c in finals))) == ["7", "b"]
    full = reassemble(chunks[::-1])  # any arrival order of the chunks
    for tid in tracks:
        mine = [(ti, p) for ti, k, p in stream if k == tid]
        t_ref, xy_ref = validate_poses([m[0] for m in mine], np.array([m[1] for m in mine]))
        np.testing.assert_array_equal(full[tid].t, t_ref)
        np.testing.assert_allclose(full[tid].xy, xy_ref)
        assert np.all(np.diff(full[tid].t) > 0)
    assert full[7].length_m == pytest.approx(np.linalg.norm([1.0, 0.2]) * 3.9, rel=0.05)


def test_a_track_without_updates_is_finished_by_the_timeout():
    st = TrajectoryStitcher(chunk_size=100, timeout_s=0.5)
    out = []
    for ti, p in zip(*_walk(5)):
        out += st.add(1, ti, p)
    assert out == []  # nothing full yet
    out += st.add(2, 2.0, [5.0, 5.0])  # 1.6 s after track 1's last pose
    assert [c.track_id for c in out] == [1] and out[0].final and len(out[0].t) == 5
    assert st.finished == [1]
    out = st.tick(10.0)
    assert [c.track_id for c in out] == [2] and out[0].final


def test_late_poses_are_dropped_and_counted():
    st = TrajectoryStitcher(chunk_size=2)
    chunks = st.add(1, 0.0, [0, 0])
    chunks += st.add(1, 0.2, [0.2, 0])
    chunks += st.add(1, 0.1, [0.1, 0])  # out of order but not yet chosen: sorted in
    chunks += st.add(1, 0.3, [0.3, 0])
    chunks += st.add(1, 0.05, [9, 9])  # 0.05 already chosen: dropped
    assert st.late_dropped == 1
    traj = reassemble(chunks + st.end_all())[1]
    np.testing.assert_allclose(traj.t, [0.0, 0.1, 0.2, 0.3])


def test_bad_input():
    st = TrajectoryStitcher()
    with pytest.raises(ValueError, match="not finite"):
        st.add(1, 0.0, [np.nan, 0.0])
    with pytest.raises(ValueError, match=r"\(x, y\)"):
        st.add(1, 0.0, [0.0, 0.0, 0.0])
    with pytest.raises(ValueError, match="chunk_size"):
        TrajectoryStitcher(chunk_size=0)
    with pytest.raises(ValueError, match="sequence ids"):
        reassemble([Chunk(1, 0, np.zeros(1), np.zeros((1, 2))), Chunk(1, 2, np.ones(1), np.zeros((1, 2)))])
    t, xy = validate_poses([], np.zeros((0, 2)))
    assert t.shape == (0,) and xy.shape == (0, 2)
    assert st.end("never seen") == []


def test_a_runs_track_history_is_written_as_stitched_trajectories(tmp_path):
    import pandas as pd

    from hriml.perception.people_tracker import track_uuid
    from hriml.perception.people_tracking_eval import RunResult, write_trajectories

    t, xy = _walk(30)
    hist = {0: np.column_stack([t, xy]), 5: np.column_stack([t[:10] + 5.0, xy[:10] + 2.0])}
    n, n_chunks, mean_len = write_trajectories(RunResult(metrics={}, track_history=hist), tmp_path / "tr.csv",
                                               chunk_size=7)
    df = pd.read_csv(tmp_path / "tr.csv")
    assert n == 2 and n_chunks == 5 + 2 and len(df) == 40
    assert set(df.uuid) == {track_uuid(0), track_uuid(5)}
    np.testing.assert_allclose(df[df.track_id == 0][["x", "y"]].to_numpy(), xy)
    assert mean_len == pytest.approx((np.linalg.norm(xy[-1] - xy[0]) + np.linalg.norm(xy[9] - xy[0])) / 2)
