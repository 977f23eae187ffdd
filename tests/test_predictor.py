"""The Predictor protocol: PyTorch and ONNX Runtime backends agree, the NumPy beam loop equals torch's beam
search, and bad inputs or files each stop with one clear error.

The tiny models are built here (random weights, hidden size 8) and shared with tests/test_export.py through
:func:`tiny_checkpoint` / :func:`tiny_export`, cached per session.
"""

from __future__ import annotations

import itertools
import math
from pathlib import Path

import numpy as np
import onnx
import pytest
import torch
from omegaconf import OmegaConf

import hriml
from hriml.runtime.export import export_onnx, parity_poses
from hriml.runtime.predictor import (
    OnnxPredictor,
    Predictor,
    TorchPredictor,
    beam_search_numpy,
    check_window,
    load_predictor,
)
from hriml.skeleton import INHARD17
from hriml.training.forecast_module import ForecastModule

CONF = Path(hriml.__file__).parent / "conf" / "model"
TABLE1 = ["seq2seq_base", "seq2seq_rc", "seq2seq_rc_bi", "seq2seq_am_rc_bi", "seq2seq_t2v32", "seq2seq_t2v64",
          "seq2seq_t2v128", "seq2seq_beam"]
T_IN, T_OUT, FPS = 12, 8, 15.0
_CACHE: dict = {}


def build_module(row: str, hidden: int = 8, t_in: int = T_IN, t_out: int = T_OUT, layout: str = "INHARD17",
                 seed: int = 0) -> ForecastModule:
    """A Table 1 row's config (``conf/model/<row>.yaml``) at a small hidden size, with random weights: the
    zero-initialised residual head is perturbed so the forecast is not the trivial zero-velocity one."""
    cfg = OmegaConf.load(CONF / f"{row}.yaml")
    net = OmegaConf.to_container(cfg.net, resolve=True)
    net["hidden_size"] = hidden
    torch.manual_seed(seed)
    module = ForecastModule(net=net, layout=layout, t_in=t_in, t_out=t_out, fps=FPS, canonicalize=cfg.canonicalize,
                            scale=(0.4, 0.4, 0.4), name=cfg.name)
    with torch.no_grad():
        for p in module.parameters():
            p.add_(0.1 * torch.randn_like(p))
    return module.eval()


def tiny_checkpoint(root: Path, row: str, **kw) -> Path:
    """``<root>/<row>/checkpoints/best.ckpt`` in the format :func:`load_forecast_module` reads."""
    path = Path(root) / row / "checkpoints" / "best.ckpt"
    if path.is_file():
        return path
    module = build_module(row, **kw)
    path.parent.mkdir(parents=True, exist_ok=True)
    torch.save({"state_dict": module.state_dict(), "hyper_parameters": dict(module.hparams)}, path)
    return path


def _root(tmp_path_factory) -> Path:
    if "root" not in _CACHE:
        _CACHE["root"] = tmp_path_factory.mktemp("tiny_models")
    return _CACHE["root"]


def tiny_export(tmp_path_factory, row: str):
    """(checkpoint, ExportReport) of a row, exported once per session."""
    key = ("export", row)
    if key not in _CACHE:
        ckpt = tiny_checkpoint(_root(tmp_path_factory), row)
        _CACHE[key] = (ckpt, export_onnx(ckpt, log_to_mlflow=False))
    return _CACHE[key]


@pytest.fixture(scope="session")
def point_model(tmp_path_factory):
    return tiny_export(tmp_path_factory, "seq2seq_t2v64")


@pytest.fixture(scope="session")
def beam_model(tmp_path_factory):
    return tiny_export(tmp_path_factory, "seq2seq_beam")


def _both(model, **kw):
    ckpt, report = model
    return load_predictor(ckpt, **kw), load_predictor(report.path, **kw)


# --- the two backends agree --------------------------------------------------------------------------------

def test_both_backends_are_predictors_with_the_models_attributes(point_model):
    tp, op = _both(point_model, threads=1)
    assert isinstance(tp, TorchPredictor) and isinstance(op, OnnxPredictor)
    for p in (tp, op):
        assert isinstance(p, Predictor)
        assert (p.layout, p.n_joints, p.fps, p.t_in, p.t_out, p.name) == ("INHARD17", 17, FPS, T_IN, T_OUT,
                                                                          "seq2seq_t2v64")
    assert (tp.backend, op.backend) == ("torch", "onnxruntime")
    assert op.threads == 1 and op.ort_version and op.n_params == tp.n_params > 0


def test_torch_and_onnx_agree_on_single_batched_and_longer_windows(point_model):
    tp, op = _both(point_model)
    module = build_module("seq2seq_t2v64")  # the same weights (same seed), as an independent reference
    long = parity_poses("INHARD17", FPS, 4, T_IN + 9, seed=5)
    with torch.no_grad():
        ref = module.forecaster(torch.from_numpy(long[:, -T_IN:])).numpy()  # the last t_in frames
    for p in (tp, op):
        batched = p.predict(long)
        assert batched.shape == (4, T_OUT, 17, 3) and batched.dtype == np.float32
        np.testing.assert_allclose(batched, ref, atol=1e-4)
        single = p.predict(long[2].astype(np.float64))  # (T, J, 3), float64 accepted
        assert single.shape == (T_OUT, 17, 3)
        np.testing.assert_allclose(single, ref[2], atol=1e-4)
        np.testing.assert_allclose(p.predict(long[:, -T_IN:]), batched, atol=1e-6)
    assert np.abs(ref - long[:, -1:]).max() > 0.01  # the random model does forecast motion
    # the raw (unchecked) call is the same graph
    np.testing.assert_allclose(op.raw(np.ascontiguousarray(long[:, -T_IN:])), ref, atol=1e-4)


def test_beam_loop_in_numpy_equals_torch_beam_search(beam_model):
    tp, op = _both(beam_model)
    assert tp.beam_width == op.beam_width == 4  # the config's beam_width
    x = parity_poses("INHARD17", FPS, 5, T_IN + 3, seed=11)
    module = build_module("seq2seq_beam")
    with torch.no_grad():
        ref_traj, ref_scores = module.forecaster.beam_search(torch.from_numpy(x[:, -T_IN:]), beam_width=4, top_k=4)
    for p in (tp, op):
        traj, scores = p.predict_beams(x, top_k=4)
        assert traj.shape == (5, 4, T_OUT, 17, 3) and scores.shape == (5, 4)
        np.testing.assert_allclose(traj, ref_traj.numpy(), atol=1e-4)
        np.testing.assert_allclose(scores, ref_scores.numpy(), rtol=1e-5, atol=1e-3)
        assert (np.diff(scores, axis=1) <= 0).all()  # best first
        np.testing.assert_allclose(p.predict(x), ref_traj[:, 0].numpy(), atol=1e-4)  # predict = best beam
        t1, s1 = p.predict_beams(x[0], top_k=2)  # a single window: no batch axis
        assert t1.shape == (2, T_OUT, 17, 3) and s1.shape == (2,)
    # beam_width=1: the model's point forecast (mixture mean fed back), on both backends
    tp1, op1 = _both(beam_model, beam_width=1)
    with torch.no_grad():
        mean = module.forecaster(torch.from_numpy(x[:, -T_IN:])).numpy()
    np.testing.assert_allclose(tp1.predict(x), mean, atol=1e-5)
    np.testing.assert_allclose(op1.predict(x), mean, atol=1e-4)
    assert op1.encoder_session is None  # the sidecar graphs are only loaded for beam search


def test_numpy_beam_search_with_full_width_is_the_exhaustive_optimum():
    """Independent of torch's beam search: with width M**t_out nothing is pruned, so the best beam must be the
    best of all M**t_out component sequences, scored by brute force."""
    module = build_module("seq2seq_beam", t_out=2)
    net = module.forecaster.net
    M, T = net.n_mixtures, 2
    x = torch.from_numpy(parity_poses("INHARD17", FPS, 2, T_IN, seed=3))
    xb, _, _ = module.forecaster.to_body(x)
    xb = xb.reshape(2, T_IN, -1)
    with torch.no_grad():
        enc_states, keys, s0 = net.encode(xb)

        def step(y, s, e, k):
            (lg, mu, ls), s_new = net.decode_step(*(torch.from_numpy(a) for a in (y, s, e, k)))
            return lg.numpy(), mu.numpy(), ls.numpy(), s_new.numpy()

        encoded = {"y0": xb[:, -1].numpy(), "enc_states": enc_states.numpy(), "keys": keys.numpy(),
                   "s0": s0.numpy()}
        traj, scores = beam_search_numpy(encoded, step, M ** T, 1, M, T)
        for b in range(2):
            best, best_seq = -math.inf, None
            for seq in itertools.product(range(M), repeat=T):
                y, s, total, ys = xb[b:b + 1, -1], s0[:, b:b + 1], 0.0, []
                for m in seq:
                    (lg, mu, ls), s = net.decode_step(y, s, enc_states[b:b + 1], keys[b:b + 1])
                    total += float(net.component_log_likelihood(lg, ls)[0, m])
                    y = mu[:, m]
                    ys.append(y[0])
                if total > best:
                    best, best_seq = total, torch.stack(ys)
            assert scores[b, 0] == pytest.approx(best, rel=1e-5)
            np.testing.assert_allclose(traj[b, 0], best_seq.numpy(), atol=1e-5)


def test_onnx_predictor_serves_evaluation_like_the_module(beam_model):
    from hriml.data.synthetic import generate_sequence, make_subjects
    from hriml.data.windows import WindowDataset
    from hriml.training.evaluation import evaluate_forecaster

    seq = generate_sequence(make_subjects(1, seed=4)[0], np.random.default_rng(4), duration_s=8.0, fps=FPS)
    ds = WindowDataset([seq], T_IN, T_OUT, stride=4)
    tp, op = _both(beam_model)
    assert tp.as_module() is tp.forecaster  # a checkpoint is evaluated as the module itself
    for beam in (None, 4):
        a = evaluate_forecaster(tp.as_module(), ds, FPS, beam_width=beam, baselines=False)["per_step"]
        b = evaluate_forecaster(op.as_module(), ds, FPS, beam_width=beam, baselines=False)["per_step"]
        np.testing.assert_allclose(a["mpjpe_mm"], b["mpjpe_mm"], atol=1e-2)


# --- bad input: one clear error each, on both backends -----------------------------------------------------

@pytest.mark.parametrize("backend", ["torch", "onnxruntime"])
def test_bad_windows_give_one_clear_error_each(point_model, backend):
    p = _both(point_model)[backend == "onnxruntime"]
    good = parity_poses("INHARD17", FPS, 2, T_IN, seed=1)
    cases = [
        (good[0, 0], r"expected shape \(T, 17, 3\) or \(B, T, 17, 3\) for layout INHARD17, got \(17, 3\)"),
        (good[..., :2], r"expected 3 coordinates \(x, y, z in metres\) per joint, got 2"),
        (good[:, :, :8], r"expected 17 joints of layout INHARD17, got 8"),
        (good[:, :5], rf"window of 5 frames is shorter than the model's input of {T_IN} frames"),
        (np.array([["a"]]), "expected a numeric array"),
    ]
    for bad, msg in cases:
        with pytest.raises(ValueError, match=msg):
            p.predict(bad)
    nan = good.copy()
    nan[1, -2, INHARD17.index("r_wrist"), 0] = np.nan
    with pytest.raises(ValueError, match=rf"NaN/inf at window 1, frame {T_IN - 2} .*joint 'r_wrist'"):
        p.predict(nan)
    older = np.concatenate([nan[:, :1], nan], axis=1)
    older[:, 0] = np.nan  # a frame before the window used is not looked at
    with pytest.raises(ValueError, match="NaN"):
        p.predict(older)  # but the NaN inside it still is
    older[1, -2] = good[1, -2]
    assert p.predict(older).shape == (2, T_OUT, 17, 3)
    with pytest.raises(ValueError, match="sequence at 30 FPS, but the model expects 15 FPS"):
        p.predict(good, fps=30)
    assert p.predict(good, fps=15.0).shape == (2, T_OUT, 17, 3)
    if p.output == "point":
        with pytest.raises(ValueError, match="predict_beams needs a mixture-output model"):
            p.predict_beams(good)


def test_check_window_uses_the_last_frames_only():
    x = np.random.default_rng(0).normal(size=(20, 17, 3)).astype(np.float32)  # every frame its own values
    x[:5] = np.nan  # older than the window: not looked at
    w, single = check_window(x, "INHARD17", 12)
    assert single and w.shape == (1, 12, 17, 3)
    np.testing.assert_array_equal(w[0], x[-12:])  # the last 12 frames, in order
    batch, single = check_window(np.stack([x, 2 * x]), "INHARD17", 12)
    assert not single and batch.shape == (2, 12, 17, 3)
    np.testing.assert_array_equal(batch[1], 2 * x[-12:])
    with pytest.raises(ValueError):  # the reversed copy has its NaN frames inside the window
        check_window(x[::-1].copy(), "INHARD17", 12)


def test_beam_width_options_are_checked(point_model, beam_model):
    with pytest.raises(ValueError, match="beam search needs a mixture-output model"):
        load_predictor(point_model[1].path, beam_width=4)
    with pytest.raises(ValueError, match="beam_width must be an integer >= 1"):
        load_predictor(beam_model[0], beam_width=0)
    tp, op = _both(beam_model)
    for p in (tp, op):
        with pytest.raises(ValueError, match=r"top_k must be in 1..min\(beam_width, n_mixtures\*\*t_out\) = 4"):
            p.predict_beams(parity_poses("INHARD17", FPS, 1, T_IN), top_k=5)


# --- bad files --------------------------------------------------------------------------------------------

def _add_graph() -> onnx.ModelProto:
    h = onnx.helper
    a = h.make_tensor_value_info("a", onnx.TensorProto.FLOAT, [1])
    y = h.make_tensor_value_info("y", onnx.TensorProto.FLOAT, [1])
    graph = h.make_graph([h.make_node("Add", ["a", "a"], ["y"])], "add", [a], [y])
    return h.make_model(graph, opset_imports=[h.make_opsetid("", 17)])


def test_bad_files_give_one_clear_error_each(tmp_path, point_model, beam_model):
    with pytest.raises(FileNotFoundError, match="no such ONNX file"):
        load_predictor(tmp_path / "missing.onnx")
    with pytest.raises(FileNotFoundError, match="no such checkpoint file"):
        load_predictor(tmp_path / "missing.ckpt")
    corrupt = tmp_path / "corrupt.onnx"
    corrupt.write_bytes(point_model[1].path.read_bytes()[:500])  # a truncated export
    with pytest.raises(ValueError, match="corrupt.onnx: not a loadable ONNX file"):
        load_predictor(corrupt)
    text = tmp_path / "notes.onnx"
    text.write_text("these are not the weights you are looking for\n")
    with pytest.raises(ValueError, match="not a loadable ONNX file"):
        load_predictor(text)
    foreign = tmp_path / "add.onnx"
    onnx.save(_add_graph(), foreign)
    with pytest.raises(ValueError, match=r"add.onnx: no hriml metadata \(missing key hriml.format_version\)"):
        load_predictor(foreign)
    # an hriml export with one metadata key removed: the error names it
    model = onnx.load(str(point_model[1].path))
    keep = [p for p in model.metadata_props if p.key != "hriml.t_in"]
    del model.metadata_props[:]
    model.metadata_props.extend(keep)
    stripped = tmp_path / "stripped.onnx"
    onnx.save(model, stripped)
    with pytest.raises(ValueError, match="hriml metadata incomplete: missing key hriml.t_in"):
        load_predictor(stripped)
    # a checkpoint of another model
    other = tmp_path / "other.ckpt"
    torch.save({"state_dict": {}, "hyper_parameters": {"kind": "some.other.model"}}, other)
    with pytest.raises(ValueError, match="expected an hriml pose-forecaster checkpoint"):
        load_predictor(other)
    # backend and file disagree
    with pytest.raises(ValueError, match="backend 'onnxruntime' needs an ONNX file"):
        load_predictor(point_model[0], backend="onnxruntime")
    with pytest.raises(ValueError, match="backend 'torch' needs a .ckpt checkpoint"):
        load_predictor(point_model[1].path, backend="torch")
    # a beam export opened at its sidecar, or missing one
    files = beam_model[1].files
    with pytest.raises(ValueError, match="this is the encoder graph of a beam-search export"):
        load_predictor(files["encoder"])
    lonely = tmp_path / "lonely.onnx"
    lonely.write_bytes(files["forecaster"].read_bytes())
    with pytest.raises(FileNotFoundError, match="the encoder graph of lonely.onnx is missing"):
        load_predictor(lonely)
    assert load_predictor(lonely, beam_width=1).predict(parity_poses("INHARD17", FPS, 1, T_IN)[0]).shape == \
        (T_OUT, 17, 3)
