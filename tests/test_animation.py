"""Pictures that move (issue 16): an evaluation window and a replayed repetition as GIFs. A GIF is written, opens
with Pillow, has one frame per sample at the expected size; the artists of frame k hold the input's joints; a bad
``animate_windows`` is one clear error; ``hriml-evaluate`` / ``hriml-replay ... animate=true`` write them."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from hriml.runtime.lineup import build_predictors
from hriml.sim.replay_animation import repetition_animation, write_repetition_gifs
from hriml.sim.scenarios import DangerZone, HandFollowing
from hriml.skeleton import get_layout
from hriml.training.animation import (
    DEFAULT_WINDOWS,
    PAST,
    PREDICTION,
    TRUTH,
    bone_segments,
    choose_windows,
    window_animation,
    write_window_gifs,
)
from test_predictor import tiny_checkpoint

T_IN, T_OUT, K = 4, 3, 2


@pytest.fixture(scope="module")
def window():
    """A seeded UPPER8 window: past, truth, prediction and two beams (metres, z up)."""
    rng = np.random.default_rng(0)
    rest = np.array([[0, 0, 1.7], [0, 0, 1.5], [-0.2, 0, 1.45], [0.2, 0, 1.45], [-0.3, 0, 1.2], [0.3, 0, 1.2],
                     [-0.35, 0, 0.95], [0.35, 0, 0.95]])
    past = rest + rng.normal(0, 0.01, (T_IN, 8, 3)).cumsum(0)
    truth = past[-1] + rng.normal(0, 0.01, (T_OUT, 8, 3)).cumsum(0)
    prediction = truth + 0.03
    beams = np.stack([prediction + 0.02 * (b + 1) for b in range(K)])
    return past, truth, prediction, beams


def _xyz(line) -> np.ndarray:
    return np.stack([np.asarray(a, dtype=np.float64) for a in line.get_data_3d()], axis=1)


def test_a_window_gif_opens_with_one_frame_per_sample_at_its_size(window, tmp_path):
    past, truth, prediction, beams = window
    path = window_animation(past, truth, prediction, "UPPER8", 15.0, beams=beams).save(tmp_path / "w.gif")
    with Image.open(path) as im:
        assert im.format == "GIF" and im.size == (640, 320) and im.n_frames == T_IN + T_OUT
    assert [p.name for p in tmp_path.iterdir()] == ["w.gif"]  # nothing half-written beside it


def test_frame_k_draws_the_input_joints_in_each_panel(window):
    past, truth, prediction, beams = window
    anim = window_animation(past, truth, prediction, "UPPER8", 15.0, beams=beams, title="w")
    wrist = get_layout("UPPER8").index("r_wrist")
    anim.update(1)  # a past frame: the observed pose in grey in both panels, no beams
    for name in ("truth", "prediction"):
        joints, bones = anim.artists[name]
        np.testing.assert_allclose(_xyz(joints)[wrist], past[1, wrist])
        assert joints.get_color() == PAST
    assert not anim.artists["beam0"][0].get_visible()
    k = T_IN + 2  # the third forecast frame
    anim.update(k)
    np.testing.assert_allclose(_xyz(anim.artists["truth"][0]), truth[2])
    np.testing.assert_allclose(_xyz(anim.artists["prediction"][0])[wrist], prediction[2, wrist])
    np.testing.assert_allclose(_xyz(anim.artists["beam1"][0]), beams[1, 2])
    np.testing.assert_allclose(_xyz(anim.artists["prediction"][1]), bone_segments(prediction[2],
                                                                                   get_layout("UPPER8").bones))
    assert anim.artists["truth"][0].get_color() == TRUTH and anim.artists["prediction"][0].get_color() == PREDICTION
    assert "t = +0.20 s (forecast)" in anim.fig.get_suptitle()


def test_bad_window_arrays_are_named(window):
    past, truth, prediction, _ = window
    with pytest.raises(ValueError, match="past expected"):
        window_animation(past[..., :2], truth, prediction, "UPPER8", 15.0)
    with pytest.raises(ValueError, match="truth and prediction"):
        window_animation(past, truth, prediction[:2], "UPPER8", 15.0)


def test_choose_windows_defaults_to_the_first_window_of_each_sequence():
    seq = np.array([0, 0, 0, 1, 1, 2, 3, 4, 5])
    assert choose_windows(None, 9, seq) == [0, 3, 5, 6][:DEFAULT_WINDOWS]
    assert choose_windows([5, 2, 5], 9, seq) == [5, 2] and choose_windows(np.int64(4), 9, seq) == [4]


@pytest.mark.parametrize("bad", [[9], [-1], [1.5], ["a"], [True], [], "3", 2.0])
def test_a_bad_animate_windows_is_one_clear_error(bad):
    with pytest.raises(ValueError, match=r"animate_windows=.*(not a window index|expected a list).*0\.\.8"):
        choose_windows(bad, 9, np.zeros(9, np.int64))


def test_write_window_gifs_names_the_files_by_window(window, tmp_path):
    past, truth, prediction, _ = window
    ex = {"past": np.stack([past] * 3), "target": np.stack([truth] * 3), "model": np.stack([prediction] * 3)}
    paths = write_window_gifs(ex, [2, 0], tmp_path, "UPPER8", 15.0)
    assert [p.name for p in paths] == ["window_2.gif", "window_0.gif"] and all(p.is_file() for p in paths)


# --- a replayed repetition ---------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def baselines():
    return build_predictors([], ["zero_velocity", "constant_velocity"], "UPPER8", 15.0, 1, 3)


def test_a_repetition_frame_draws_the_person_the_hand_sent_and_the_end_effector(baselines, tmp_path):
    scn = HandFollowing(duration_s=1.5, repetitions=1, preroll_s=2.5)
    records = scn.run(baselines, variants=["medium"], repetitions=1, trace_reps=1)
    anim = repetition_animation(records, scn, "medium", fps=4.0, window_s=1.0)
    tr = {r.predictor: r.trace for r in records}
    obs = tr["zero_velocity"]["sensed"]
    k = anim.n_frames - 1
    anim.update(k)
    c = np.searchsorted(obs.capture_t, anim.times[k], side="right") - 1
    i = np.searchsorted(tr["zero_velocity"]["t"], anim.times[k], side="right") - 1
    top, front = anim.artists["sensed"]
    np.testing.assert_allclose(np.stack(top.get_data(), 1), obs.joints[c][:, [0, 1]])
    np.testing.assert_allclose(np.stack(front.get_data(), 1), obs.joints[c][:, [0, 2]])
    np.testing.assert_allclose(np.stack(anim.artists["hand"][1].get_data(), 1), obs.truth[c, [scn.joint]][:, [0, 2]])
    for p in baselines:
        np.testing.assert_allclose(np.stack(anim.artists[f"ee:{p}"][0].get_data(), 1), tr[p]["ee"][[i]][:, [0, 1]])
        np.testing.assert_allclose(np.stack(anim.artists[f"prediction:{p}"][1].get_data(), 1),
                                   tr[p]["prediction"][[i]][:, [0, 2]])
    with Image.open(anim.save(tmp_path / "hf.gif")) as im:
        assert im.size == (720, 352) and im.n_frames == anim.n_frames == len(anim.times) == 9


def test_a_danger_zone_repetition_shows_the_zone_around_the_fixed_end_effector(baselines, tmp_path):
    scn = DangerZone(planes=["XY"], repetitions=1)
    records = scn.run(baselines, repetitions=1, trace_reps=1)
    anim = repetition_animation(records, scn, "XY", fps=2.0, window_s=0.5)
    zone = anim.fig.axes[0].patches[0]
    assert zone.get_radius() == pytest.approx(0.30) and tuple(zone.center) == tuple(scn.end_effector[[0, 1]])
    np.testing.assert_allclose(np.stack(anim.artists["ee:zero_velocity"][1].get_data(), 1)[0],
                               scn.end_effector[[0, 2]])
    with pytest.raises(ValueError, match="no traced run of variant 'XZ'"):
        repetition_animation(records, scn, "XZ")
    assert not write_repetition_gifs([], scn, tmp_path)


# --- the command lines -------------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def env(tmp_path_factory) -> dict:
    e = dict(os.environ, HYDRA_FULL_ERROR="0", MLFLOW_TRACKING_URI=f"sqlite:///{tmp_path_factory.mktemp('ml')}/m.db")
    e.pop("HRIML_DEBUG", None)
    return e


def _run(module: str, args: list[str], env: dict, cwd: Path) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", module, *args], cwd=cwd, env=env, capture_output=True, text=True,
                          timeout=600)


SYNTHETIC = ["data.synthetic.n_subjects=5", "data.synthetic.sequences_per_subject=1", "data.synthetic.duration_s=6",
             "data.synthetic.val_subjects=[S04]", "data.synthetic.test_subjects=[S05]", "figures=false"]


@pytest.mark.slow  # two hriml-evaluate runs (~35 s); the GIF writer itself is tested above
def test_evaluate_animate_writes_a_gif_per_window_with_beams(tmp_path, env):
    ckpt = tiny_checkpoint(tmp_path / "models", "seq2seq_beam", layout="UPPER8", t_in=6, t_out=4)
    out = tmp_path / "ev"
    r = _run("hriml.apps.evaluate", [f"ckpt={ckpt}", *SYNTHETIC, f"out_dir={out}", "animate=true",
                                     "animate_windows=[3,0]"], env, tmp_path)
    assert r.returncode == 0, r.stderr[-3000:]
    assert sorted(p.name for p in (out / "animations").iterdir()) == ["window_0.gif", "window_3.gif"]
    with Image.open(out / "animations" / "window_3.gif") as im:
        assert im.n_frames == 6 + 4 and im.size == (640, 320)
    bad = _run("hriml.apps.evaluate", [f"ckpt={ckpt}", *SYNTHETIC, f"out_dir={tmp_path / 'bad'}", "animate=true",
                                       "animate_windows=[0,100000]"], env, tmp_path)
    assert bad.returncode == 2 and bad.stderr.strip().splitlines()[-1].startswith(
        "hriml-evaluate: error: animate_windows=[0, 100000]: 100000 is not a window index")
    assert not (tmp_path / "bad" / "summary.md").exists()  # checked before the evaluation


def test_replay_animate_writes_a_gif_per_variant(tmp_path, env):
    out = tmp_path / "rep"
    r = _run("hriml.apps.replay", ["scenario.repetitions=1", "scenario.duration_s=1", "scenario.preroll_s=2.5",
                                   "variants=[medium]", "figures=false", "mlflow=false", "animate=true",
                                   f"hydra.run.dir={out}"], env, tmp_path)
    assert r.returncode == 0, r.stderr[-3000:]
    with Image.open(out / "animations" / "hand_following_medium.gif") as im:
        assert im.size == (720, 352) and im.n_frames > 1
    bad = _run("hriml.apps.replay", ["scenario=passby_online", "animate=true", f"hydra.run.dir={tmp_path / 'p'}"],
               env, tmp_path)
    assert bad.returncode == 2 and "animate=true: only the robot tests" in bad.stderr
