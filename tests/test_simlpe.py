"""siMLPe (issue 14, item 4): shapes, the DCT, a fresh model is zero-velocity, gradients, training through
ForecastModule, hriml-train end to end, and the ONNX export with parity and load_predictor."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch
from hydra import compose, initialize_config_module
from hydra.utils import instantiate
from omegaconf import OmegaConf

import hriml
import hriml.apps.train as train_app
from hriml.models.registry import build_forecast_net
from hriml.models.seq2seq import Seq2SeqForecaster
from hriml.models.simlpe import SiMLPe, count_parameters, dct_matrix
from hriml.runtime.export import export_onnx, parity_poses
from hriml.runtime.predictor import OnnxPredictor, TorchPredictor, load_predictor
from hriml.training.checkpoint import load_forecast_module
from hriml.training.fitted_baselines import fit_ridge
from hriml.training.forecast_module import ForecastModule
from hriml.training.tasks import build_forecast_module, fit_linear_part

CONF = Path(hriml.__file__).parent / "conf" / "model" / "simlpe.yaml"
F, T_IN, T_OUT, FPS = 51, 12, 8, 15.0


def _perturbed(m: torch.nn.Module, sd: float = 0.1, seed: int = 0) -> torch.nn.Module:
    torch.manual_seed(seed)
    with torch.no_grad():
        for p in m.parameters():
            p.add_(sd * torch.randn_like(p))
    return m


def _module(t_in: int = T_IN, t_out: int = T_OUT, **net) -> ForecastModule:
    cfg = OmegaConf.load(CONF)
    spec = {**OmegaConf.to_container(cfg.net, resolve=True), **net}
    return ForecastModule(net=spec, layout="INHARD17", t_in=t_in, t_out=t_out, fps=FPS, canonicalize=cfg.canonicalize,
                          scale=(0.4, 0.4, 0.4), loss=cfg.loss, name=cfg.name)


# --- the network --------------------------------------------------------------------------------------------

@pytest.mark.parametrize("t_in,t_out", [(12, 8), (8, 8), (6, 15)])
@pytest.mark.parametrize("norm_axis", ["spatial", "temporal"])
def test_shapes_and_the_last_t_in_frames_of_a_longer_input(t_in, t_out, norm_axis):
    m = _perturbed(SiMLPe(F, t_out, t_in, n_blocks=3, norm_axis=norm_axis)).eval()
    assert m.output == "point" and m.n_frames == max(t_in, t_out)
    x = torch.randn(5, t_in + 7, F)
    with torch.no_grad():
        y = m(x)
        assert y.shape == (5, t_out, F)
        torch.testing.assert_close(y, m(x[:, -t_in:]))  # only the last t_in frames count
    assert not torch.allclose(y, x[:, -1:].expand_as(y))  # perturbed: not the zero-velocity forecast


def test_bad_settings_and_short_inputs_are_refused():
    with pytest.raises(ValueError, match="norm_axis"):
        SiMLPe(F, T_OUT, T_IN, norm_axis="both")
    with pytest.raises(ValueError, match="t_in must be an integer >= 1"):
        SiMLPe(F, T_OUT, 0)
    with pytest.raises(ValueError, match=r"T >= t_in = 12"):
        SiMLPe(F, T_OUT, T_IN)(torch.zeros(2, T_IN - 1, F))
    with pytest.raises(ValueError, match=r"\(batch, T >= t_in = 12, 51\)"):
        SiMLPe(F, T_OUT, T_IN)(torch.zeros(2, T_IN, F - 3))


@pytest.mark.parametrize("t_in,t_out", [(12, 8), (6, 15)])
def test_a_fresh_model_is_exactly_zero_velocity(t_in, t_out):
    torch.manual_seed(1)
    m = SiMLPe(F, t_out, t_in, n_blocks=4)
    x = torch.randn(3, t_in, F)
    y = m(x)
    assert torch.equal(y, x[:, -1:].expand(3, t_out, F))  # fc_out is zero: y = x_T exactly


def test_a_wider_hidden_dim_counts_its_parameters_and_starts_at_zero_velocity():
    m = SiMLPe(F, 15, 30, n_blocks=16, hidden_dim=128)
    # fc_in F -> 128 and fc_out 128 -> F; per block: temporal FC 30 * 30 + 30, spatial LN 2 * 128
    assert count_parameters(m) == (51 * 128 + 128) + (128 * 51 + 51) + 16 * (30 * 30 + 30 + 2 * 128)
    x = torch.randn(2, 30, F)
    assert torch.equal(m(x), x[:, -1:].expand(2, 15, F))
    with pytest.raises(ValueError, match="hidden_dim must be an integer >= 1"):
        SiMLPe(F, 15, 30, hidden_dim=0)


@pytest.mark.parametrize("n", [1, 2, 12, 30])
def test_dct_is_orthonormal_and_idct_inverts_it(n):
    d = dct_matrix(n).double()
    torch.testing.assert_close(d @ d.T, torch.eye(n, dtype=torch.float64), atol=1e-6, rtol=0)
    x = torch.randn(4, n, F, dtype=torch.float64)
    torch.testing.assert_close(d.T @ (d @ x), x, atol=1e-5, rtol=0)  # IDCT(DCT(x)) = x
    # row 0 is the mean (times sqrt n), row 1 a half cosine: the DCT-II of scipy's norm="ortho"
    torch.testing.assert_close(d[0], torch.full((n,), 1 / np.sqrt(n), dtype=torch.float64), atol=1e-7, rtol=0)
    if n > 1:
        i = torch.arange(n, dtype=torch.float64)
        torch.testing.assert_close(d[1], np.sqrt(2 / n) * torch.cos(np.pi * (i + 0.5) / n), atol=1e-7, rtol=0)


def test_dct_is_not_a_saved_weight_and_the_checkpoint_round_trips():
    m = SiMLPe(F, T_OUT, T_IN, n_blocks=2)
    assert "dct" not in m.state_dict() and count_parameters(m) == sum(p.numel() for p in m.parameters())
    m2 = SiMLPe(F, T_OUT, T_IN, n_blocks=2)
    m2.load_state_dict(_perturbed(m).state_dict())
    x = torch.randn(2, T_IN, F)
    torch.testing.assert_close(m(x), m2(x))


def test_gradients_reach_every_parameter():
    m = SiMLPe(F, T_OUT, T_IN, n_blocks=3)
    x, target = torch.randn(4, T_IN, F), torch.randn(4, T_OUT, F)
    ((m(x) - target) ** 2).mean().backward()
    assert m.fc_out.weight.grad.abs().sum() > 0  # fresh: only the zero output layer has a gradient yet
    m.zero_grad()
    _perturbed(m)
    ((m(x) - target) ** 2).mean().backward()
    for name, p in m.named_parameters():
        assert p.grad is not None and torch.isfinite(p.grad).all() and p.grad.abs().sum() > 0, name


def test_parameter_count_of_the_default_config():
    m = _module(t_in=30, t_out=15).forecaster.net  # the seed's 2 s in, 1 s out at 15 FPS
    assert isinstance(m, SiMLPe) and (m.n_blocks, m.norm_axis, m.t_in) == (16, "spatial", 30)
    # fc_in + fc_out: 2 (51 * 51 + 51); per block: temporal FC 30 * 30 + 30, spatial LN 2 * 51
    assert count_parameters(m) == 2 * (51 * 51 + 51) + 16 * (30 * 30 + 30 + 2 * 51) == 21816


# --- the registry gives t_in only to a network that takes it ----------------------------------------------

def test_registry_passes_t_in_only_where_the_constructor_takes_it():
    s = build_forecast_net({"_target_": "hriml.models.seq2seq.Seq2SeqForecaster", "hidden_size": 8},
                           n_features=F, t_out=T_OUT, t_in=T_IN)
    assert isinstance(s, Seq2SeqForecaster)
    m = build_forecast_net({"_target_": "hriml.models.simlpe.SiMLPe", "n_blocks": 2}, n_features=F, t_out=T_OUT,
                           t_in=T_IN)
    assert isinstance(m, SiMLPe) and m.t_in == T_IN
    with pytest.raises(ValueError, match=r"keys \['t_in'\] are set by the data"):
        build_forecast_net({"_target_": "hriml.models.simlpe.SiMLPe", "t_in": 5}, n_features=F, t_out=T_OUT,
                           t_in=T_IN)
    with pytest.raises(ValueError, match="does not take these settings"):
        build_forecast_net({"_target_": "hriml.models.simlpe.SiMLPe", "hidden_size": 8}, n_features=F,
                           t_out=T_OUT, t_in=T_IN)


# --- training -----------------------------------------------------------------------------------------------

def test_training_through_forecast_module_lowers_the_loss():
    torch.manual_seed(0)
    module = _module(n_blocks=4).train()
    seq = torch.from_numpy(parity_poses("INHARD17", FPS, 16, T_IN + T_OUT, seed=3))
    past, future = seq[:, :T_IN], seq[:, T_IN:]
    opt = torch.optim.Adam(module.parameters(), lr=1e-3)
    losses = []
    for _ in range(60):
        opt.zero_grad()
        loss = module._loss(past, future)
        loss.backward()
        opt.step()
        losses.append(loss.item())
    assert np.isfinite(losses).all() and losses[-1] < 0.7 * losses[0], losses[::10]


def test_hriml_train_runs_end_to_end(tmp_path):
    run = tmp_path / "run"
    with initialize_config_module("hriml.conf", version_base="1.3"):
        cfg = compose("train", overrides=["model=simlpe", "experiment=smoke", "logger=none", "evaluate.figures=false",
                                          "callbacks.progress_bar.refresh_rate=0", f"+run_dir={run}"])
    metrics = train_app.train(cfg)
    assert metrics["model"] == "simlpe" and metrics["n_params"] == 21816 and metrics["hidden_size"] == 0
    assert metrics["steps"] == 40 and (metrics["t_in"], metrics["t_out"]) == (30, 15)
    for ms in (330, 720, 1000):
        assert np.isfinite(metrics[f"model/mpjpe_mm_{ms}"]) and np.isfinite(metrics[f"zero_velocity/mpjpe_mm_{ms}"])
    # 40 steps from the zero-velocity start: it has not wandered off it
    assert metrics["model/mpjpe_mm_1000"] < 1.5 * metrics["zero_velocity/mpjpe_mm_1000"]
    module = load_forecast_module(metrics["best_checkpoint"])
    assert isinstance(module.forecaster.net, SiMLPe) and module.forecaster.net.t_in == 30


# --- export ------------------------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def exported(tmp_path_factory):
    module = _module(n_blocks=3)
    _perturbed(module, sd=0.05)
    ckpt = tmp_path_factory.mktemp("simlpe") / "run" / "checkpoints" / "best.ckpt"
    ckpt.parent.mkdir(parents=True)
    torch.save({"state_dict": module.state_dict(), "hyper_parameters": dict(module.hparams)}, ckpt)
    return module.eval(), ckpt, export_onnx(ckpt, log_to_mlflow=False)


def test_export_passes_parity_at_other_batches_and_lengths(exported):
    _, ckpt, report = exported
    assert report.path == ckpt.parent.parent / "export" / "simlpe.onnx" and report.path.is_file()
    assert set(report.files) == {"forecaster"} and report.output == "point"
    assert set(report.parity) == {(b, t) for b in (1, 3, 16) for t in (T_IN, T_IN + 7)}
    assert 0 <= report.max_error <= 1e-4


def test_load_predictor_of_the_onnx_file_matches_pytorch(exported):
    module, ckpt, report = exported
    op, tp = load_predictor(report.path, threads=1), load_predictor(ckpt)
    assert isinstance(op, OnnxPredictor) and isinstance(tp, TorchPredictor)
    assert (op.name, op.t_in, op.t_out, op.output, op.beam_width) == ("simlpe", T_IN, T_OUT, "point", 1)
    assert op.n_params == tp.n_params == count_parameters(module.forecaster.net)
    long = parity_poses("INHARD17", FPS, 4, T_IN + 9, seed=5)
    with torch.no_grad():
        ref = module.forecaster(torch.from_numpy(long[:, -T_IN:])).numpy()
    for p in (op, tp):
        y = p.predict(long)
        assert y.shape == (4, T_OUT, 17, 3) and y.dtype == np.float32
        np.testing.assert_allclose(y, ref, atol=1e-4)
        np.testing.assert_allclose(p.predict(long[1]), ref[1], atol=1e-4)
    with pytest.raises(ValueError, match="shorter than the model's input of 12 frames"):
        op.predict(long[:, :T_IN - 1])


def test_export_of_a_padded_window_longer_future_than_past(tmp_path):
    module = _perturbed(_module(t_in=6, t_out=15, n_blocks=2, norm_axis="temporal"), sd=0.05)
    ckpt = tmp_path / "run" / "checkpoints" / "best.ckpt"
    ckpt.parent.mkdir(parents=True)
    torch.save({"state_dict": module.state_dict(), "hyper_parameters": dict(module.hparams)}, ckpt)
    report = export_onnx(ckpt, log_to_mlflow=False, batch_sizes=(1, 4))
    assert set(report.parity) == {(b, t) for b in (1, 4) for t in (6, 13)} and report.max_error <= 1e-4
    y = load_predictor(report.path).predict(parity_poses("INHARD17", FPS, 2, 9, seed=2))
    assert y.shape == (2, 15, 17, 3) and np.isfinite(y).all()


# --- a residual on a linear forecast (model.net.linear_history) ---------------------------------------------

def test_with_a_linear_part_the_output_is_that_forecast_plus_the_mlp():
    net = _perturbed(SiMLPe(F, T_OUT, T_IN, n_blocks=2, linear_history=5), sd=0.05)
    x = torch.randn(3, T_IN + 4, F)
    plain = SiMLPe(F, T_OUT, T_IN, n_blocks=2)
    plain.load_state_dict({k: v for k, v in net.state_dict().items() if not k.startswith("linear.")})
    with torch.no_grad():  # the same MLP on the last pose: the difference is the linear part's own delta
        got, mlp_on_last = net(x), plain(x)
        delta = net.linear(x[:, -T_IN:]) - x[:, -1:]
    torch.testing.assert_close(got, mlp_on_last + delta, atol=1e-5, rtol=0)
    fresh = SiMLPe(F, T_OUT, T_IN, n_blocks=2, linear_history=5)  # untrained: zero-velocity still
    assert torch.equal(fresh(x), x[:, -1:].expand(-1, T_OUT, -1))
    for bad in (1, T_IN + 1, 2.5):
        with pytest.raises(ValueError, match="linear_history"):
            SiMLPe(F, T_OUT, T_IN, linear_history=bad)


def test_export_of_a_model_with_a_linear_part(tmp_path):
    module = _perturbed(_module(n_blocks=2, linear_history=6), sd=0.05)
    ckpt = tmp_path / "run" / "checkpoints" / "best.ckpt"
    ckpt.parent.mkdir(parents=True)
    torch.save({"state_dict": module.state_dict(), "hyper_parameters": dict(module.hparams)}, ckpt)
    report = export_onnx(ckpt, log_to_mlflow=False, batch_sizes=(1, 4))
    assert report.max_error <= 1e-4
    long = parity_poses("INHARD17", FPS, 2, T_IN + 3, seed=4)
    with torch.no_grad():
        ref = module.eval().forecaster(torch.from_numpy(long)).numpy()
    np.testing.assert_allclose(load_predictor(report.path).predict(long), ref, atol=1e-4)


def test_hriml_train_starts_the_linear_part_at_the_training_splits_ridge():
    with initialize_config_module("hriml.conf", version_base="1.3"):
        cfg = compose("train", overrides=["model=simlpe", "experiment=smoke", "model.net.linear_history=10",
                                          "model.ridge_alpha=1e-3"])
    dm = instantiate(cfg.data, _convert_="all")
    dm.setup("fit")
    module = build_forecast_module(cfg, dm)
    assert float(module.forecaster.scale[0]) != pytest.approx(1.0)  # fitted in the scaled frame all the same
    fit_linear_part(cfg, dm, module)
    ridge = fit_ridge(dm.dataset("train"), dm.layout, n_frames=10, alpha=1e-3, seed=int(cfg.seed))
    past = torch.stack([dm.dataset("val")[i][0] for i in range(0, len(dm.dataset("val")), 7)])
    with torch.no_grad():  # zero-initialised MLP output: the model is the ridge forecaster, whatever the scale
        torch.testing.assert_close(module.forecaster(past), ridge(past), atol=2e-4, rtol=0)
        assert not torch.allclose(module.forecaster(past), past[:, -1:].expand(-1, dm.t_out, -1, -1), atol=1e-3)
    cfg.model.ridge_alpha = None  # null: the linear part stays at zero
    fresh = build_forecast_module(cfg, dm)
    fit_linear_part(cfg, dm, fresh)
    assert not fresh.forecaster.net.linear.linear.weight.any()
