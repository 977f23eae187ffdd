"""Properties of the INHARD-like synthetic generator (hriml.data.synthetic).

Expectations come from the generator's contract and from human motion, not from its own output: rigid
bones, anthropometric ranges, human wrist speeds, feet on the floor, determinism, subject-disjoint splits,
and the closed form of the minimum-jerk profile.
"""

from __future__ import annotations

import numpy as np
import pytest

from hriml.data import synthetic as syn
from hriml.data.sequence import MotionSequence, resample
from hriml.skeleton import INHARD17

FPS = 120.0


@pytest.fixture(scope="module")
def small() -> list[MotionSequence]:
    # 3 subjects x 3 sessions (one per speed) x 20 s
    return syn.generate_dataset(n_subjects=3, sequences_per_subject=3, duration_s=20.0, seed=0)


@pytest.fixture(scope="module")
def subjects16() -> list[syn.Subject]:
    return syn.make_subjects(16, seed=0)


def _j(name: str) -> int:
    return INHARD17.index(name)


# ------------------------------------------------------------------------------------------ min-jerk


def test_minimum_jerk_closed_form():
    # Flash & Hogan: x(s) = 10 s^3 - 15 s^4 + 6 s^5
    s = np.linspace(0.0, 1.0, 2001)
    x = syn.minimum_jerk(s)
    np.testing.assert_allclose(x, 10 * s**3 - 15 * s**4 + 6 * s**5, atol=1e-12)
    assert x[0] == 0.0 and x[-1] == pytest.approx(1.0)
    assert syn.minimum_jerk(0.5) == pytest.approx(0.5)
    np.testing.assert_allclose(x + x[::-1], 1.0, atol=1e-12)  # point symmetry about (0.5, 0.5)
    # zero velocity and acceleration at both ends: derivative helpers and finite differences agree
    for end in (0.0, 1.0):
        assert syn.minimum_jerk(end, 1) == pytest.approx(0.0, abs=1e-12)
        assert syn.minimum_jerk(end, 2) == pytest.approx(0.0, abs=1e-12)
    h = s[1] - s[0]
    v_fd = np.gradient(x, h)
    a_fd = np.gradient(v_fd, h)
    np.testing.assert_allclose(syn.minimum_jerk(s, 1)[2:-2], v_fd[2:-2], atol=1e-4)
    np.testing.assert_allclose(syn.minimum_jerk(s, 2)[5:-5], a_fd[5:-5], atol=1e-3)
    assert abs(v_fd[0]) < 1e-4 and abs(v_fd[-1]) < 1e-4
    # peak velocity 15/8 at the midpoint
    assert v_fd.max() == pytest.approx(1.875, rel=1e-4)
    assert s[np.argmax(v_fd)] == pytest.approx(0.5, abs=1e-3)
    with pytest.raises(ValueError):
        syn.minimum_jerk(0.3, derivative=3)


# ------------------------------------------------------------------------------------------ subjects


def test_subjects_anthropometry(subjects16):
    assert [s.id for s in subjects16] == [f"S{i:02d}" for i in range(1, 17)]
    statures = np.array([s.stature for s in subjects16])
    assert np.all((statures >= 1.55) & (statures <= 1.95))
    assert statures.std() > 0.03  # a spread of body sizes, not one body
    assert {s.handedness for s in subjects16} == {"left", "right"}
    assert all(0.8 <= s.speed_factor <= 1.25 for s in subjects16)
    # segment lengths follow the Winter / Drillis-Contini ratios within the +-6 % personal factor
    for s in subjects16:
        for name in ("upper_arm", "forearm", "thigh", "shank"):
            ratio = getattr(s, name) / s.stature
            assert ratio == pytest.approx(syn.ANTHROPOMETRIC_RATIOS[name], rel=0.065)
        # a standing person's shoulders are near 0.818 H (Winter)
        shoulder = s.ankle_height + s.shank + s.thigh + s.hip_drop + s.lumbar + s.thoracic + s.shoulder_rise
        assert shoulder / s.stature == pytest.approx(0.818, abs=0.03)


def test_subjects_do_not_depend_on_n():
    assert syn.make_subjects(3, seed=0) == syn.make_subjects(16, seed=0)[:3]
    assert syn.make_subjects(3, seed=0) != syn.make_subjects(3, seed=1)


# ------------------------------------------------------------------------------------------ sequences


def test_sequence_format(small):
    assert len(small) == 9
    for s in small:
        assert isinstance(s, MotionSequence)
        assert s.poses.dtype == np.float32 and s.poses.shape == (int(20 * FPS), 17, 3)
        assert s.layout == "INHARD17" and s.fps == FPS and s.source == "synthetic"
        assert s.speed in syn.SPEEDS and (s.task in syn.TASKS or s.task == "session")
        assert np.isfinite(s.poses).all() and (s.confidence == 1).all()
        tpf = s.meta["task_per_frame"]
        assert tpf.shape == (len(s),) and tpf.min() >= 0 and tpf.max() < len(syn.TASKS)
        segs = s.meta["task_segments"]
        assert segs[0]["start"] == 0 and segs[-1]["end"] == len(s)
        assert all(a["end"] == b["start"] for a, b in zip(segs, segs[1:]))  # contiguous, no gaps
    # speeds are balanced over a subject's sessions
    assert sorted(s.speed for s in small if s.subject == "S01") == sorted(syn.SPEEDS)


def test_bones_rigid_per_subject(small, subjects16):
    by_id = {s.id: s for s in subjects16}
    names = [f"{INHARD17.joints[p]}-{INHARD17.joints[c]}" for c, p in INHARD17.bones]
    per_subject: dict[str, list[np.ndarray]] = {}
    for s in small:
        per_subject.setdefault(s.subject, []).append(INHARD17.bone_lengths(s.poses))
    for subj, parts in per_subject.items():
        L = np.concatenate(parts).astype(np.float64)  # all frames of all its sequences
        assert (L.max(0) - L.min(0)).max() < 1e-4, subj
        expected = by_id[subj].bone_lengths()
        np.testing.assert_allclose(L.mean(0), [expected[n] for n in names], atol=1e-4)


def test_segment_lengths_differ_between_subjects(small):
    means = {}
    for s in small:
        means[s.subject] = INHARD17.bone_lengths(s.poses).mean(0)
    ids = sorted(means)
    for i in range(len(ids)):
        for k in range(i + 1, len(ids)):
            assert np.abs(means[ids[i]] - means[ids[k]]).max() > 0.005  # > 5 mm on some bone


def test_skeleton_height_matches_stature(small, subjects16):
    by_id = {s.id: s for s in subjects16}
    for s in small:
        H = by_id[s.subject].stature
        top = s.poses[:, _j("head"), 2].max()
        assert 0.85 * H < top < H  # the head joint (head centre) is below the vertex, near 0.93 H upright


def test_feet_on_floor_and_head_above_shoulders(small):
    for s in small:
        P = s.poses
        assert P[..., 2].min() > -0.03  # nothing below the floor by more than a few cm
        ankles = P[:, [_j("r_ankle"), _j("l_ankle")], 2]
        assert ankles.max() < 0.2  # feet stay near the floor (small steps only)
        # planted most of the time at ankle height (~0.039 H, 6-8 cm)
        assert 0.04 < np.median(ankles) < 0.09
        shoulders = np.maximum(P[:, _j("r_shoulder"), 2], P[:, _j("l_shoulder"), 2])
        assert (P[:, _j("head"), 2] > shoulders).all()
        assert (P[:, _j("pelvis"), 2] > P[:, [_j("r_knee"), _j("l_knee")], 2].max(1)).all()


def test_wrist_speeds_human_and_ordered_by_speed(small):
    peaks: dict[str, list[float]] = {sp: [] for sp in syn.SPEEDS}
    for s in small:
        # finite differences at 120 FPS, both wrists
        idx = [_j("r_wrist"), _j("l_wrist")]
        v = np.linalg.norm(np.diff(s.poses[:, idx].astype(np.float64), axis=0), axis=-1) * FPS
        np.testing.assert_allclose(v, syn.wrist_speeds(s), rtol=1e-6)
        assert np.percentile(v, 99) < 3.0
        assert v.max() < 3.0  # peak well inside a human range
        peaks[s.speed].append(v.max())
    med = {sp: np.median(p) for sp, p in peaks.items()}
    assert med["fast"] > med["medium"] > med["slow"]
    assert 0.3 < med["slow"] < 1.2 and 1.2 < med["fast"] < 3.0


def test_all_tasks_appear():
    seqs = syn.generate_dataset(n_subjects=1, sequences_per_subject=3, duration_s=40.0, seed=0)
    seen = set()
    for s in seqs:
        seen |= {syn.TASKS[i] for i in np.unique(s.meta["task_per_frame"])}
    assert seen == set(syn.TASKS)
    assert len(syn.TASKS) == 13 and len(set(syn.TASKS)) == 13


@pytest.mark.parametrize("task", syn.TASKS)
def test_each_task_repeated(task, subjects16):
    rng = np.random.default_rng(1)
    s = syn.generate_sequence(subjects16[0], rng, "fast", tasks=[task], duration_s=12.0)
    assert s.task == task
    assert (s.meta["task_per_frame"] == syn.TASKS.index(task)).all()
    L = INHARD17.bone_lengths(s.poses)
    assert (L.max(0) - L.min(0)).max() < 1e-4
    for seg in s.meta["task_segments"]:
        if seg["complete"]:  # a task instance lasts several seconds
            assert 4.0 - 1 / FPS <= (seg["end"] - seg["start"]) / FPS <= 20.0


def test_task_instance_durations(small):
    d = [(g["end"] - g["start"]) / FPS for s in small for g in s.meta["task_segments"] if g["complete"]]
    assert len(d) >= 9
    assert min(d) >= 4.0 - 1 / FPS and max(d) <= 20.0
    assert 4.5 < np.median(d) < 12.0


def test_random_world_placement(small):
    # pelvis position and facing (normal of the hip line) vary between sessions
    pos = np.array([s.poses[:, _j("pelvis"), :2].mean(0) for s in small])
    assert np.ptp(pos, axis=0).max() > 1.0
    hips = np.array([(s.poses[0, _j("l_hip")] - s.poses[0, _j("r_hip")])[:2] for s in small])
    facing = np.arctan2(-hips[:, 0], hips[:, 1])  # left-hip direction rotated by -90 deg = forward
    spread = np.abs(np.angle(np.exp(1j * (facing[:, None] - facing[None, :]))))
    assert spread.max() > np.pi / 4


def test_dominant_hand_moves_more(small, subjects16):
    by_id = {s.id: s for s in subjects16}
    path = {}
    for s in small:
        v = syn.wrist_speeds(s).sum(0)  # (right, left) path length x fps
        path.setdefault(s.subject, np.zeros(2))
        path[s.subject] += v
    for subj, (r, left) in path.items():
        if by_id[subj].handedness == "right":
            assert r > left
        else:
            assert left > r


# ------------------------------------------------------------------------------------------ determinism


def test_same_seed_same_data_other_seed_other_data():
    a = syn.generate_dataset(n_subjects=2, sequences_per_subject=2, duration_s=5.0, seed=7)
    b = syn.generate_dataset(n_subjects=2, sequences_per_subject=2, duration_s=5.0, seed=7)
    c = syn.generate_dataset(n_subjects=2, sequences_per_subject=2, duration_s=5.0, seed=8)
    assert len(a) == len(b) == len(c) == 4
    for x, y in zip(a, b):
        assert np.array_equal(x.poses, y.poses)
        assert np.array_equal(x.meta["task_per_frame"], y.meta["task_per_frame"])
        assert (x.subject, x.speed, x.task) == (y.subject, y.speed, y.task)
    assert all(not np.array_equal(x.poses, z.poses) for x, z in zip(a, c))


def test_sessions_of_a_subject_differ(small):
    s1 = [s for s in small if s.subject == "S01"]
    assert not np.allclose(s1[0].poses, s1[1].poses)


# ------------------------------------------------------------------------------------------ splits, resampling


def test_split_by_subject_disjoint():
    seqs = syn.generate_dataset(n_subjects=16, sequences_per_subject=1, duration_s=1.0, seed=0)
    split = syn.split_by_subject(seqs)
    assert set(split) == {"train", "val", "test"}
    subj = {k: {s.subject for s in v} for k, v in split.items()}
    assert subj["val"] == {"S13", "S14"} and subj["test"] == {"S15", "S16"}
    assert not (subj["train"] & subj["val"] or subj["train"] & subj["test"] or subj["val"] & subj["test"])
    assert sum(len(v) for v in split.values()) == len(seqs)
    with pytest.raises(ValueError):
        syn.split_by_subject(seqs, val_subjects=("S13",), test_subjects=("S13",))


def test_resample_to_15fps_keeps_bones(small):
    for s in small[:3]:
        ref = INHARD17.bone_lengths(s.poses).astype(np.float64).mean(0)
        r = resample(s, 15.0)
        # frame k at k/15 s spanning the input's duration (T-1)/120 s
        assert len(r) == int(np.floor((len(s) - 1) / FPS * 15.0 + 1e-9)) + 1 == (len(s) - 1) // 8 + 1
        assert r.fps == 15.0
        # 120/15 = 8: every output frame is an input frame, so bones are kept exactly
        assert np.abs(INHARD17.bone_lengths(r.poses) - ref).max() < 1e-4
        # a non-integer ratio interpolates between frames 1/120 s apart; a bone turning at w rad/s
        # shortens by about L (w dt)^2 / 8 < 1 mm for w < 20 rad/s: the honest tolerance is 1 mm, not 1 cm
        r50 = resample(s, 50.0)
        L50 = INHARD17.bone_lengths(r50.poses)
        assert np.abs(L50 - ref).max() < 1e-3
        assert (L50 <= ref + 1e-4).all()  # interpolation can only shorten a rigid bone


# ------------------------------------------------------------------------------------------ statistics, errors


def test_dataset_statistics(small):
    st = syn.dataset_statistics(small)
    assert {"segment_lengths", "wrist_speed", "task_durations", "subjects"} <= set(st)
    seg = st["segment_lengths"]
    assert len(seg) == 3 * len(INHARD17.bones) and seg["std_m"].max() < 1e-4
    ws = st["wrist_speed"]
    assert list(ws.index) == list(syn.SPEEDS)
    assert (ws["p50"] <= ws["p90"]).all() and (ws["p90"] <= ws["p99"]).all() and (ws["p99"] <= ws["max"]).all()
    assert ws.loc["fast", "p99"] > ws.loc["medium", "p99"] > ws.loc["slow", "p99"]
    td = st["task_durations"]
    assert list(td.index) == list(syn.TASKS)
    ok = td["count"] > 0
    assert (td.loc[ok, "min_s"] <= td.loc[ok, "mean_s"]).all() and (td.loc[ok, "mean_s"] <= td.loc[ok, "max_s"]).all()


def test_write_statistics(tmp_path):
    out = tmp_path / "synthetic"
    syn.write_statistics(out, seed=0)
    names = sorted(p.name for p in out.iterdir())
    assert names == sorted(["stats.md", "segment_lengths.csv", "wrist_speed.csv", "task_durations.csv", "subjects.csv"])
    md = (out / "stats.md").read_text()
    assert "hriml-bench synthetic-stats --out" in md.splitlines()[2]
    assert "| fast" in md and "| screw" in md


def test_bad_arguments(subjects16):
    rng = np.random.default_rng(0)
    with pytest.raises(ValueError, match="speed"):
        syn.generate_sequence(subjects16[0], rng, speed="sprint")
    with pytest.raises(ValueError, match="task"):
        syn.generate_sequence(subjects16[0], rng, tasks=["juggle"])
    with pytest.raises(ValueError):
        syn.make_subjects(0)
