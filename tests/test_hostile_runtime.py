"""The runtime against hostile inputs (issue 13, "nothing silently wrong, nothing lost"): a diverged or corrupt
model is refused at ``predict`` on both backends and online, timestamps too large for float64 to resolve the
frames and buffer sizes from absurd settings are refused at once, exported files are readable by other users
(``0666 & ~umask``), and an ONNX file of another hriml model is named for what it is."""

from __future__ import annotations

import os
import stat
import time
import tracemalloc
from pathlib import Path

import numpy as np
import onnx
import pytest
import torch
from onnx import numpy_helper

from hriml.files import atomic_path, atomic_write
from hriml.models.action import ActionClassifier
from hriml.models.pose3d import Pose3DNet
from hriml.runtime.export import export_onnx, parity_poses
from hriml.runtime.export_action import export_action
from hriml.runtime.export_pose3d import export_pose3d
from hriml.runtime.online import MAX_RATE_HZ, OnlinePredictor
from hriml.runtime.predictor import NonFiniteOutputError, TorchPredictor, load_predictor
from test_online import CVPredictor
from test_online import J as J_UPPER8
from test_predictor import FPS, T_IN, T_OUT, _add_graph, _root, build_module, tiny_checkpoint, tiny_export

TINY_POSE3D = {"width": 0.5, "stages": 1, "head_channels": 16, "res_blocks": 1, "in_channels": 2}


@pytest.fixture
def umask_022():
    """The usual umask for the test's duration; the expected file mode is 0o644."""
    old = os.umask(0o022)
    try:
        yield 0o666 & ~0o022
    finally:
        os.umask(old)


def _mode(path: Path) -> int:
    return stat.S_IMODE(os.stat(path).st_mode)


def _nan_weights(module):
    with torch.no_grad():
        for p in module.parameters():
            p.fill_(float("nan"))
    return module


def _tiny_action_onnx(path: Path) -> Path:
    torch.manual_seed(0)
    export_action(ActionClassifier(hidden=(8, 8, 8, 8)), path, batch_sizes=(1,))
    return path


def _tiny_pose3d_onnx(path: Path) -> Path:
    torch.manual_seed(0)
    export_pose3d(Pose3DNet(**TINY_POSE3D).eval(), path, example_hw=(32, 48), checks=((1, 32, 48),))
    return path


# --- item 1: a diverged or corrupt model -------------------------------------------------------------------

def test_torch_predictor_refuses_a_diverged_models_forecast():
    p = TorchPredictor(_nan_weights(build_module("seq2seq_base")).forecaster, fps=FPS, name="diverged",
                       source="runs/x/best.ckpt")
    x = parity_poses("INHARD17", FPS, 2, T_IN)
    with pytest.raises(NonFiniteOutputError,
                       match=r"model 'diverged' \(runs/x/best.ckpt\) produced non-finite values .*diverged or its "
                             r"file is corrupt"):
        p.predict(x)
    with pytest.raises(ValueError, match="non-finite"):  # a ValueError like every input check
        p.predict(x[0])


def test_beam_search_refuses_a_diverged_mixture_model():
    p = TorchPredictor(_nan_weights(build_module("seq2seq_beam")).forecaster, fps=FPS, name="beam")
    x = parity_poses("INHARD17", FPS, 1, T_IN)[0]
    with pytest.raises(NonFiniteOutputError, match="model 'beam', beam search, produced non-finite values"):
        p.predict_beams(x, top_k=1)
    with pytest.raises(NonFiniteOutputError, match="model 'beam' produced non-finite"):
        p.predict(x)


def test_onnx_predictor_refuses_a_corrupt_files_forecast(tmp_path_factory, tmp_path):
    _, report = tiny_export(tmp_path_factory, "seq2seq_base")
    model = onnx.load(str(report.path))
    for init in model.graph.initializer:
        arr = numpy_helper.to_array(init)
        if arr.dtype == np.float32 and arr.size > 3:  # the weights, not shape constants
            init.CopyFrom(numpy_helper.from_array(np.full_like(arr, np.nan), init.name))
    bad = tmp_path / "corrupt_weights.onnx"
    onnx.save(model, bad)
    p = load_predictor(bad)
    with pytest.raises(NonFiniteOutputError, match=r"corrupt_weights.onnx\) produced non-finite values"):
        p.predict(parity_poses("INHARD17", FPS, 1, T_IN)[0])


def test_online_predictor_refuses_nan_from_its_predictor_with_the_shared_error():
    class NaNPredictor(CVPredictor):
        name = "nan-model"

        def predict(self, past):
            return np.full((self.t_out, self.n_joints, 3), np.nan)

    op = OnlinePredictor(NaNPredictor())
    for k in range(20):
        op.push(100.0 + k / 15.0, np.ones((J_UPPER8, 3)))
    with pytest.raises(NonFiniteOutputError, match="OnlinePredictor: predictor 'nan-model' produced non-finite"):
        op.predict_at([0.3])


# --- item 4: timestamps float64 cannot resolve -------------------------------------------------------------

def test_timestamps_too_large_to_resolve_frames_are_refused():
    op = OnlinePredictor(CVPredictor())
    pose = np.ones((J_UPPER8, 3))
    with pytest.raises(ValueError, match=r"t=1e\+18 s is too large to resolve frames at 15 FPS.*seconds since a "
                                         r"start time"):
        op.push(1e18, pose)
    assert op.status.n_accepted == 0
    for bad in (np.nan, np.inf, -np.inf):
        with pytest.raises(ValueError, match="timestamp must be finite"):
            op.push(bad, pose)
    # epoch seconds (time.time(), ~1.7e9) still resolve the frames: a still person stays still
    t0 = 1.7e9
    for k in range(20):
        op.push(t0 + k / 15.0, pose)
    grid, _ = op.grid_window()
    np.testing.assert_allclose(np.diff(grid), 1.0 / 15.0, atol=1e-6)
    np.testing.assert_allclose(op.predict_at([0.3])[0], pose, atol=1e-5)


# --- item 8: settings that size the ring buffer --------------------------------------------------------------

@pytest.mark.parametrize("kw, match", [
    (dict(max_rate_hz=1e9), r"max_rate_hz must be in \(0, 1000\] Hz .*got 1000000000\.0"),
    (dict(max_gap_s=1e9), r"max_gap_s must be in \(0, 1\] s .*input window, 10 frames at 15 FPS.*got 1000000000"),
    (dict(max_missing_joint_s=1e9), r"max_missing_joint_s must be in \[0, 1\] s .*got 1000000000"),
])
def test_absurd_buffer_settings_are_refused_without_allocating(kw, match):
    tracemalloc.start()
    t = time.perf_counter()
    try:
        with pytest.raises(ValueError, match=match):
            OnlinePredictor(CVPredictor(), **kw)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert peak < 1 << 20 and time.perf_counter() - t < 1.0


def test_buffer_limits_are_the_documented_ones():
    fast = OnlinePredictor(CVPredictor(), max_rate_hz=MAX_RATE_HZ, max_gap_s=1.0, max_missing_joint_s=1.0)
    assert fast.capacity == int(np.ceil((9 / 15 + 1.0) * 1000)) + 2  # (t_in - 1) / fps + 1 s at 1000 Hz
    long = CVPredictor(t_in=45)  # a 3 s window: gaps up to 3 s
    assert OnlinePredictor(long, max_gap_s=3.0).max_gap_s == 3.0
    with pytest.raises(ValueError, match=r"max_gap_s must be in \(0, 3\] s"):
        OnlinePredictor(long, max_gap_s=3.5)
    with pytest.raises(ValueError, match=r"predictor.fps must be a finite number in \(0, 1000\] FPS, "
                                         r"got 1000000000\.0"):
        OnlinePredictor(CVPredictor(fps=1e9))
    assert OnlinePredictor(CVPredictor(fps=500.0)).max_rate_hz == MAX_RATE_HZ  # 4 x fps, capped


# --- item 10: exported files are readable by others -----------------------------------------------------------

def test_atomic_path_gives_the_umask_mode_and_leaves_nothing_on_error(tmp_path, umask_022):
    target = tmp_path / "sub" / "file.bin"
    with atomic_path(target) as tmp:
        assert tmp.parent == target.parent and tmp != target
        tmp.write_bytes(b"new")
    assert target.read_bytes() == b"new" and _mode(target) == umask_022
    with pytest.raises(RuntimeError, match="boom"):
        with atomic_path(target) as tmp:
            tmp.write_bytes(b"half")
            raise RuntimeError("boom")
    assert target.read_bytes() == b"new" and sorted(p.name for p in target.parent.iterdir()) == ["file.bin"]
    atomic_write(tmp_path / "w.txt", lambda p: Path(p).write_text("x"))
    assert _mode(tmp_path / "w.txt") == umask_022


def test_exported_forecaster_files_get_the_umask_mode(tmp_path_factory, tmp_path, umask_022):
    ckpt = tiny_checkpoint(_root(tmp_path_factory), "seq2seq_beam")
    report = export_onnx(ckpt, out=tmp_path / "beam.onnx", batch_sizes=(1,), lengths=(T_IN,), log_to_mlflow=False)
    assert set(report.files) == {"forecaster", "encoder", "decoder_step"}
    for role, path in report.files.items():
        assert _mode(path) == umask_022, f"{role}: mode {oct(_mode(path))}"
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(p.name for p in report.files.values())
    assert load_predictor(report.path).predict(parity_poses("INHARD17", FPS, 1, T_IN)[0]).shape == (T_OUT, 17, 3)


def test_exported_pose3d_and_action_files_get_the_umask_mode(tmp_path, umask_022):
    for path in (_tiny_pose3d_onnx(tmp_path / "pose3d.onnx"), _tiny_action_onnx(tmp_path / "action.onnx")):
        assert _mode(path) == umask_022, f"{path.name}: mode {oct(_mode(path))}"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["action.onnx", "pose3d.onnx"]  # no temporary left


# --- item 11: another hriml model given to load_predictor -------------------------------------------------

def test_an_action_classifier_onnx_is_named_for_what_it_is(tmp_path):
    path = _tiny_action_onnx(tmp_path / "action_classifier.onnx")
    with pytest.raises(ValueError, match=r"action_classifier.onnx: is an hriml action classifier \(kind "
                                         r"'hriml.action_classifier/1'\), not a pose forecaster.*features_2d"):
        load_predictor(path)


def test_a_pose3d_onnx_is_named_with_or_without_metadata(tmp_path):
    path = _tiny_pose3d_onnx(tmp_path / "pose3d.onnx")
    meta = {p.key: p.value for p in onnx.load(str(path)).metadata_props}
    assert meta["hriml.kind"] == "hriml.pose3d/1" and meta["hriml.role"] == "pose3d_cnn"
    with pytest.raises(ValueError, match=r"pose3d.onnx: is an hriml 3D pose CNN \(kind 'hriml.pose3d/1'\).*"
                                         r"PerceptionChain\(cnn="):
        load_predictor(path)
    model = onnx.load(str(path))
    del model.metadata_props[:]  # as exported before the metadata was added
    old = tmp_path / "old_pose3d.onnx"
    onnx.save(model, old)
    with pytest.raises(ValueError, match=r"old_pose3d.onnx: is an hriml 3D pose CNN \(input 'image'.*without "
                                         r"hriml metadata\)"):
        load_predictor(old)


def test_a_qtc_hmm_and_an_unknown_kind_are_named_and_a_foreign_file_has_no_metadata(tmp_path):
    def with_meta(name: str, **meta) -> Path:
        model = _add_graph()
        for k, v in meta.items():
            entry = model.metadata_props.add()
            entry.key, entry.value = k, v
        onnx.save(model, tmp_path / name)
        return tmp_path / name

    with pytest.raises(ValueError, match=r"qtc.onnx: is an hriml QTC HMM classifier.*OnnxQTCClassifier"):
        load_predictor(with_meta("qtc.onnx", **{"hriml.kind": "qtc_hmm"}))
    with pytest.raises(ValueError, match=r"odd.onnx: an hriml model of kind 'hriml.other/2', not a pose forecaster"):
        load_predictor(with_meta("odd.onnx", **{"hriml.kind": "hriml.other/2", "hriml.format_version": "1"}))
    with pytest.raises(ValueError, match=r"plain.onnx: no hriml metadata .*not an ONNX file written by hriml-export"):
        load_predictor(with_meta("plain.onnx"))
