"""Tests of hriml.models.seq2seq against closed forms, reference libraries and properties."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
import torch
import torch.nn.functional as F_
from torch import Tensor
from torch import distributions as D

from hriml.models.seq2seq import (
    LOG_SCALE_MAX,
    LOG_SCALE_MIN,
    BahdanauAttention,
    Seq2SeqForecaster,
    Time2Vec,
    count_parameters,
    gmm_nll,
)

torch.set_num_threads(2)

# Table 1 rows (plus the beam-search model the paper leaves out of the table)
TABLE1 = {
    "seq2seq_2layers": dict(num_layers=2, residual=False, bidirectional=False, attention=False),
    "rc": dict(residual=True, bidirectional=False, attention=False),
    "rc_bi": dict(residual=True, bidirectional=True, attention=False),
    "am_rc_bi": dict(residual=True, bidirectional=True, attention=True),
    "t2v32_am_rc_bi": dict(time2vec=32),
    "t2v64_am_rc_bi": dict(time2vec=64),
    "t2v128_am_rc_bi": dict(time2vec=128),
    "gmm_beam": dict(time2vec=64, output="gmm", n_mixtures=3, beam_width=4),
}
CHOSEN = dict(time2vec=64, attention=True, residual=True, bidirectional=True, num_layers=1)


def gru_params(input_size: int, hidden: int) -> int:
    """Parameters of one GRU direction-layer: 3 gates x (W_i, W_h, b_i, b_h)."""
    return 3 * (hidden * (input_size + hidden) + 2 * hidden)


def linear_params(n_in: int, n_out: int, bias: bool = True) -> int:
    return n_in * n_out + (n_out if bias else 0)


# --------------------------------------------------------------------------------------------------
# Time2Vec, Eq. 11
@pytest.mark.parametrize("activation", ["sin", "cos"])
def test_time2vec_equals_eq11_closed_form(activation):
    D_in, k = 3, 4
    t2v = Time2Vec(D_in, k, activation=activation)
    omega = np.arange((k + 1) * D_in, dtype=np.float64).reshape(k + 1, D_in) * 0.1 - 0.5
    phi = np.linspace(-1.0, 1.0, k + 1)
    with torch.no_grad():
        t2v.omega.copy_(torch.tensor(omega))
        t2v.phi.copy_(torch.tensor(phi))
    x = np.array([[0.3, -1.2, 2.0], [1.0, 0.0, -0.5]])
    got = t2v(torch.tensor(x, dtype=torch.float32)).detach().numpy()
    act = math.sin if activation == "sin" else math.cos
    for n in range(x.shape[0]):
        for i in range(k + 1):
            z = sum(omega[i, d] * x[n, d] for d in range(D_in)) + phi[i]
            expected = z if i == 0 else act(z)  # i = 0: linear term; 1 <= i <= k: periodic
            assert got[n, i] == pytest.approx(expected, abs=1e-5)
    assert t2v(torch.randn(2, 7, D_in)).shape == (2, 7, k + 1)


def test_time2vec_features_are_concatenated_to_encoder_input():
    model = Seq2SeqForecaster(6, 3, hidden_size=8, time2vec=32)
    assert model.encoder.input_size == 6 + 32 + 1


# --------------------------------------------------------------------------------------------------
# Bahdanau attention, Eqs. 7-9
def test_attention_matches_hand_computed_case():
    attn = BahdanauAttention(enc_dim=2, dec_dim=1, attn_dim=1)
    with torch.no_grad():
        attn.W_h.weight.copy_(torch.tensor([[1.0, -1.0]]))
        attn.W_s.weight.copy_(torch.tensor([[2.0]]))
        attn.W_s.bias.copy_(torch.tensor([0.5]))
        attn.v.weight.copy_(torch.tensor([[3.0]]))
    h = [[1.0, 0.0], [0.0, 1.0], [2.0, 2.0]]
    s_prev = 0.25
    e = [3.0 * math.tanh((hi[0] - hi[1]) + 2.0 * s_prev + 0.5) for hi in h]  # Eq. 7
    alpha = [math.exp(ei) / sum(math.exp(ej) for ej in e) for ei in e]  # Eq. 8
    context = [sum(alpha[i] * h[i][d] for i in range(3)) for d in range(2)]  # Eq. 9

    h_t = torch.tensor([h])
    keys = attn.project_keys(h_t)
    c_got, alpha_got = attn(torch.tensor([[s_prev]]), h_t, keys)
    np.testing.assert_allclose(alpha_got[0].detach().numpy(), alpha, atol=1e-6)
    np.testing.assert_allclose(c_got[0].detach().numpy(), context, atol=1e-6)


def test_attention_weights_are_a_distribution_and_context_a_convex_combination():
    torch.manual_seed(0)
    attn = BahdanauAttention(enc_dim=6, dec_dim=4, attn_dim=5)
    h = torch.randn(3, 9, 6)
    context, alpha = attn(torch.randn(3, 4), h, attn.project_keys(h))
    assert alpha.shape == (3, 9) and (alpha >= 0).all()
    torch.testing.assert_close(alpha.sum(1), torch.ones(3))
    torch.testing.assert_close(context, (alpha.unsqueeze(-1) * h).sum(1))
    assert ((context <= h.max(1).values + 1e-6) & (context >= h.min(1).values - 1e-6)).all()


def test_keys_are_projected_once_per_sequence():
    model = Seq2SeqForecaster(6, 7, hidden_size=8).eval()
    calls = []
    model.attention.W_h.register_forward_hook(lambda *_: calls.append(1))
    model(torch.randn(2, 5, 6))
    assert len(calls) == 1


# --------------------------------------------------------------------------------------------------
# Shapes for every Table-1 configuration
@pytest.mark.parametrize("name", list(TABLE1))
def test_output_shape_for_table1_configs(name):
    torch.manual_seed(0)
    n_features, t_out = 24, 4
    model = Seq2SeqForecaster(n_features, t_out, hidden_size=16, **TABLE1[name]).eval()
    for batch, t_in in itertools.product((1, 3), (5, 30)):
        past = torch.randn(batch, t_in, n_features)
        future = model(past)
        assert future.shape == (batch, t_out, n_features) and future.dtype == torch.float32
        assert torch.isfinite(future).all()
        if model.output == "gmm":
            traj, scores = model.beam_search(past, top_k=2)
            assert traj.shape == (batch, 2, t_out, n_features) and scores.shape == (batch, 2)
            assert model.greedy_decode(past).shape == (batch, t_out, n_features)


def test_single_input_frame_works():
    model = Seq2SeqForecaster(6, 3, hidden_size=8, time2vec=8).eval()
    assert model(torch.randn(2, 1, 6)).shape == (2, 3, 6)


def test_bad_input_is_refused_with_a_clear_message():
    model = Seq2SeqForecaster(6, 3, hidden_size=8)
    with pytest.raises(ValueError, match=r"\(batch, T_in >= 1, 6\)"):
        model(torch.randn(2, 5, 7))
    with pytest.raises(ValueError, match="T_in"):
        model(torch.randn(2, 0, 6))
    with pytest.raises(ValueError, match="output='gmm'"):
        model.beam_search(torch.randn(2, 5, 6))
    with pytest.raises(ValueError, match="output"):
        Seq2SeqForecaster(6, 3, output="mse")


# --------------------------------------------------------------------------------------------------
# Residual connection: zero head -> zero-velocity forecast
@pytest.mark.parametrize("name", ["rc", "am_rc_bi", "t2v64_am_rc_bi"])
def test_residual_with_zero_head_repeats_last_pose(name):
    torch.manual_seed(0)
    model = Seq2SeqForecaster(9, 5, hidden_size=12, **TABLE1[name])
    nn_last = model.head[-1]
    with torch.no_grad():
        nn_last.weight.zero_()
        nn_last.bias.zero_()
    past = torch.randn(3, 8, 9)
    future = model(past)  # train mode: dropout before the zeroed layer changes nothing
    assert torch.equal(future, past[:, -1:].expand(3, 5, 9))


def test_gmm_residual_with_zero_head_repeats_last_pose():
    torch.manual_seed(0)
    model = Seq2SeqForecaster(9, 5, hidden_size=12, output="gmm", n_mixtures=3).eval()
    with torch.no_grad():
        model.head[-1].weight.zero_()
        model.head[-1].bias.zero_()
    past = torch.randn(2, 8, 9)
    expected = past[:, -1:].expand(2, 5, 9)
    torch.testing.assert_close(model(past), expected, rtol=0, atol=1e-6)
    assert torch.equal(model.greedy_decode(past), expected)


# --------------------------------------------------------------------------------------------------
# Training signal
def test_chosen_config_overfits_constant_velocity_data():
    g = torch.Generator().manual_seed(0)
    n_seq, t_in, t_out, n_features = 16, 10, 5, 6
    x0 = torch.randn(n_seq, 1, n_features, generator=g)
    v = 0.1 * torch.randn(n_seq, 1, n_features, generator=g)
    t = torch.arange(t_in + t_out, dtype=torch.float32).view(1, -1, 1)
    seq = x0 + v * t
    past, future = seq[:, :t_in], seq[:, t_in:]

    torch.manual_seed(0)
    model = Seq2SeqForecaster(n_features, t_out, hidden_size=32, **CHOSEN)
    opt = torch.optim.Adam(model.parameters(), lr=5e-3)  # the paper's optimiser and rate

    def eval_loss() -> float:
        model.eval()
        with torch.no_grad():
            loss = F_.mse_loss(model(past), future).item()
        model.train()
        return loss

    before = eval_loss()
    for _ in range(300):
        opt.zero_grad()
        F_.mse_loss(model(past), future).backward()
        opt.step()
    after = eval_loss()
    assert after < before / 10, (before, after)


def test_gmm_forward_with_dist_is_consistent_and_trainable():
    torch.manual_seed(0)
    M, n_features, t_out = 3, 6, 4
    model = Seq2SeqForecaster(n_features, t_out, hidden_size=12, output="gmm", n_mixtures=M)
    past, target = torch.randn(2, 5, n_features), torch.randn(2, t_out, n_features)
    point, dist = model.forward_with_dist(past)
    assert dist["logits"].shape == (2, t_out, M)
    assert dist["means"].shape == dist["log_scales"].shape == (2, t_out, M, n_features)
    mean = (torch.softmax(dist["logits"], -1).unsqueeze(-1) * dist["means"]).sum(-2)
    torch.testing.assert_close(point, mean)
    loss = gmm_nll(target, **dist) + F_.mse_loss(point, target)
    loss.backward()
    grads = [p.grad for p in model.parameters()]
    assert all(gr is not None and torch.isfinite(gr).all() for gr in grads)


# --------------------------------------------------------------------------------------------------
# Mixture NLL
def test_gmm_nll_single_component_equals_gaussian_closed_form():
    rng = np.random.default_rng(0)
    x = rng.normal(size=(4, 3, 5))
    mu = rng.normal(size=(4, 3, 1, 5))
    log_sigma = rng.uniform(-1.0, 1.0, size=(4, 3, 1, 5))
    sigma = np.exp(log_sigma)[:, :, 0]
    per_dim = 0.5 * ((x - mu[:, :, 0]) / sigma) ** 2 + np.log(sigma) + 0.5 * np.log(2 * np.pi)
    expected = per_dim.sum(-1).mean()
    f32 = lambda a: torch.tensor(a, dtype=torch.float32)  # noqa: E731
    got = gmm_nll(f32(x), torch.zeros(4, 3, 1), f32(mu), f32(log_sigma))
    assert got.item() == pytest.approx(expected, rel=1e-5)


def test_gmm_nll_matches_torch_distributions_mixture():
    torch.manual_seed(0)
    B, T, M, Fd = 4, 3, 5, 6
    target = torch.randn(B, T, Fd)
    logits, means = torch.randn(B, T, M), torch.randn(B, T, M, Fd)
    log_scales = torch.empty(B, T, M, Fd).uniform_(-1.5, 1.0)
    mixture = D.MixtureSameFamily(D.Categorical(logits=logits),
                                  D.Independent(D.Normal(means, log_scales.exp()), 1))
    expected = -mixture.log_prob(target).mean()
    torch.testing.assert_close(gmm_nll(target, logits, means, log_scales), expected, rtol=1e-5, atol=1e-5)


def test_gmm_nll_clamps_scales_and_stays_finite():
    target, means = torch.zeros(2, 3, 4), torch.zeros(2, 3, 2, 4)
    logits = torch.tensor([80.0, -80.0]).expand(2, 3, 2)
    tiny, huge = torch.full((2, 3, 2, 4), -50.0), torch.full((2, 3, 2, 4), 50.0)
    torch.testing.assert_close(gmm_nll(target, logits, means, tiny),
                               gmm_nll(target, logits, means, torch.full_like(tiny, LOG_SCALE_MIN)))
    torch.testing.assert_close(gmm_nll(target, logits, means, huge),
                               gmm_nll(target, logits, means, torch.full_like(huge, LOG_SCALE_MAX)))
    far = gmm_nll(target + 1e3, logits, means, torch.zeros_like(tiny))
    assert torch.isfinite(far) and far.item() > 1e5


# --------------------------------------------------------------------------------------------------
# Beam search
def _gmm_model(seed: int, t_out: int = 5, **kw) -> Seq2SeqForecaster:
    torch.manual_seed(seed)
    cfg = dict(hidden_size=16, output="gmm", n_mixtures=3, time2vec=8)
    cfg.update(kw)
    model = Seq2SeqForecaster(6, t_out, **cfg).eval()
    with torch.no_grad():  # spread the logits and scales so the components differ clearly
        model.head[-1].weight.mul_(5.0)
    return model


@pytest.mark.parametrize("kw", [{}, dict(attention=False, bidirectional=False, num_layers=2), dict(residual=False)])
def test_beam_width_one_equals_greedy_decode_exactly(kw):
    model = _gmm_model(1, **kw)
    past = torch.randn(4, 7, 6)
    traj, scores = model.beam_search(past, beam_width=1)
    assert traj.shape == (4, 1, 5, 6) and scores.shape == (4, 1)
    assert torch.equal(traj[:, 0], model.greedy_decode(past))


def test_beam_scores_sorted_and_top_k_distinct():
    model = _gmm_model(2)
    past = torch.randn(3, 7, 6)
    traj, scores = model.beam_search(past, beam_width=6, top_k=4)
    assert (scores[:, :-1] >= scores[:, 1:]).all()
    for b in range(3):
        for i, j in itertools.combinations(range(4), 2):
            assert not torch.equal(traj[b, i], traj[b, j])
    with pytest.raises(ValueError, match="top_k"):
        model.beam_search(past, beam_width=2, top_k=3)


def _brute_force_best(model: Seq2SeqForecaster, past: Tensor) -> Tensor:
    """Max over all M**t_out component sequences of sum_t log pi_m + log N(mu_m; mu_m, sigma_m)."""
    B, Fd = past.shape[0], model.n_features
    rows = torch.arange(B)
    best = torch.full((B,), -math.inf)
    with torch.no_grad():
        enc_states, keys, s0 = model.encode(past)
        for path in itertools.product(range(model.n_mixtures), repeat=model.t_out):
            y, s, total = past[:, -1], s0, torch.zeros(B)
            for m in path:
                (logits, means, log_scales), s = model.decode_step(y, s, enc_states, keys)
                log_pi = torch.log_softmax(logits, -1)[:, m]
                log_n = -(log_scales[:, m].sum(-1) + 0.5 * Fd * math.log(2 * math.pi))
                total = total + log_pi + log_n
                y = means[rows, m]
            best = torch.maximum(best, total)
    return best


def test_exhaustive_beam_finds_the_best_sequence_and_beats_narrower_beams():
    # Beam search is not monotone in its width in general (a pruned prefix can finish best), but a beam
    # of width >= M**t_out is exhaustive: its best score is the global optimum, >= every narrower beam.
    model = _gmm_model(3, n_mixtures=2, t_out=4)
    past = torch.randn(5, 6, 6)
    exhaustive = model.beam_search(past, beam_width=2 ** 4)[1][:, 0]
    torch.testing.assert_close(exhaustive, _brute_force_best(model, past))
    for width in (1, 2, 3, 5, 8):
        narrow = model.beam_search(past, beam_width=width)[1][:, 0]
        assert (exhaustive >= narrow - 1e-5).all()


# --------------------------------------------------------------------------------------------------
def test_eval_mode_is_deterministic_and_train_mode_uses_dropout():
    torch.manual_seed(0)
    model = Seq2SeqForecaster(9, 4, hidden_size=16, time2vec=16, dropout=0.5)
    torch.nn.init.normal_(model.head[-1].weight, std=0.1)  # a fresh residual head starts at zero (no dropout effect)
    past = torch.randn(3, 6, 9)
    model.eval()
    assert torch.equal(model(past), model(past))
    model.train()
    assert not torch.equal(model(past), model(past))


@pytest.mark.parametrize("layers,bidirectional", [(1, False), (2, False), (1, True), (2, True)])
def test_encoder_parameter_count_matches_gru_formula(layers, bidirectional):
    n_in = 24 + 65
    for hidden in (16, 80, 128):
        model = Seq2SeqForecaster(24, 3, hidden_size=hidden, num_layers=layers, bidirectional=bidirectional,
                                  time2vec=64)
        dirs = 2 if bidirectional else 1
        expected = sum(dirs * gru_params(n_in if layer == 0 else dirs * hidden, hidden) for layer in range(layers))
        assert count_parameters(model.encoder) == expected


@pytest.mark.parametrize("n_features", [24, 51])
def test_full_parameter_count_of_chosen_config(n_features):
    k, Fd = 64, n_features
    for H in (80, 128):
        model = Seq2SeqForecaster(Fd, 15, hidden_size=H, **CHOSEN)
        expected = (
            (k + 1) * (Fd + 1)  # Time2Vec omega, phi
            + 2 * gru_params(Fd + k + 1, H)  # Bi-GRU encoder
            + linear_params(2 * H, H)  # bridge to s_0
            + linear_params(2 * H, H, bias=False) + linear_params(H, H) + H  # W_h, W_s, v
            + gru_params(Fd + 2 * H, H)  # decoder GRUCell on [y; C]
            + linear_params(Fd + H + 2 * H, H) + linear_params(H, Fd)  # FC head
        )
        assert count_parameters(model) == expected


def test_onnx_export_matches_pytorch_on_other_batch_and_length(tmp_path):
    import onnxruntime as ort
    torch.manual_seed(0)
    n_features = 24
    model = Seq2SeqForecaster(n_features, 6, hidden_size=32, **CHOSEN).eval()
    path = tmp_path / "seq2seq.onnx"
    torch.onnx.export(
        model, (torch.randn(2, 12, n_features),), str(path), dynamo=False, opset_version=17,
        input_names=["past"], output_names=["future"],
        dynamic_axes={"past": {0: "batch", 1: "time"}, "future": {0: "batch"}},
    )
    opts = ort.SessionOptions()
    opts.intra_op_num_threads = 2
    session = ort.InferenceSession(str(path), opts, providers=["CPUExecutionProvider"])
    for batch, t_in in [(5, 20), (1, 3)]:
        past = torch.randn(batch, t_in, n_features)
        got = session.run(None, {"past": past.numpy()})[0]
        with torch.no_grad():
            expected = model(past).numpy()
        assert got.shape == (batch, 6, n_features)
        np.testing.assert_allclose(got, expected, atol=1e-4, rtol=0)


def test_onnx_export_of_one_gmm_decoder_step_for_beam_search(tmp_path):
    import onnxruntime as ort
    model = _gmm_model(4)

    class Step(torch.nn.Module):  # one decoder step: what a runtime beam search calls t_out times
        def __init__(self, m):
            super().__init__()
            self.m = m

        def forward(self, y_prev, s_prev, enc_states, keys):
            (logits, means, log_scales), s = self.m.decode_step(y_prev, s_prev, enc_states, keys)
            return logits, means, log_scales, s

    def inputs(rows: int, t_in: int):
        enc_states, keys, s0 = model.encode(torch.randn(rows, t_in, 6))
        return torch.randn(rows, 6), s0, enc_states, keys

    step = Step(model).eval()  # export restores the wrapper's mode, which a fresh wrapper has as train
    names = ["y_prev", "s_prev", "enc_states", "keys"]
    path = tmp_path / "step.onnx"
    with torch.no_grad():
        torch.onnx.export(
            step, inputs(2, 7), str(path), dynamo=False, opset_version=17, input_names=names,
            output_names=["logits", "means", "log_scales", "s"],
            dynamic_axes={"y_prev": {0: "rows"}, "s_prev": {1: "rows"}, "enc_states": {0: "rows", 1: "time"},
                          "keys": {0: "rows", 1: "time"}, "logits": {0: "rows"}, "means": {0: "rows"},
                          "log_scales": {0: "rows"}, "s": {1: "rows"}},
        )
        session = ort.InferenceSession(str(path), providers=["CPUExecutionProvider"])
        args = inputs(6, 11)  # batch x beams rows, another length
        got = session.run(None, {n: a.numpy() for n, a in zip(names, args)})
        assert not model.training
        expected = step(*args)
    for g, e in zip(got, expected):
        np.testing.assert_allclose(g, e.numpy(), atol=1e-4, rtol=0)


def test_fresh_residual_point_model_is_the_zero_velocity_forecaster():
    torch.manual_seed(0)
    model = Seq2SeqForecaster(9, 4, hidden_size=16, time2vec=16, input_velocity=True).eval()
    past = torch.randn(3, 6, 9)
    assert torch.equal(model(past), past[:, -1:].expand(-1, 4, -1))


def test_input_velocity_widens_the_encoder_input():
    plain = Seq2SeqForecaster(9, 4, hidden_size=16, time2vec=8)
    vel = Seq2SeqForecaster(9, 4, hidden_size=16, time2vec=8, input_velocity=True)
    assert plain.encoder.input_size == 9 + 9 and vel.encoder.input_size == 18 + 9


# --------------------------------------------------------------------------------------------------
# issue 16: the exported point forecast runs decode_step's maths with fewer operators per step
POINT_CONFIGS = {name: kw for name, kw in TABLE1.items() if kw.get("output", "point") == "point"} | {
    "two_layers_attention": dict(num_layers=2, time2vec=8),
    "attention_not_residual": dict(residual=False, time2vec=8),
    "attention_not_bidirectional": dict(bidirectional=False, input_velocity=True),
    "velocity_no_attention": dict(attention=False, input_velocity=True),
}


def _decode_step_loop(model: Seq2SeqForecaster, past: Tensor) -> Tensor:
    """The point forecast as committed before issue 16: decode_step looped over t_out."""
    enc_states, keys, s = model.encode(past)
    y, ys = past[:, -1], []
    for _ in range(model.t_out):
        y, s = model.decode_step(y, s, enc_states, keys)
        ys.append(y)
    return torch.stack(ys, dim=1)


def _random_model(kw: dict, seed: int = 0, dropout: float = 0.1) -> Seq2SeqForecaster:
    torch.manual_seed(seed)
    model = Seq2SeqForecaster(12, 5, hidden_size=16, dropout=dropout, **kw)
    for p in model.parameters():  # every parameter away from its init (the residual head starts at zero)
        torch.nn.init.normal_(p, std=0.3)
    return model


@pytest.mark.parametrize("name", POINT_CONFIGS)
def test_exported_point_rollout_equals_the_decode_step_loop(name):
    model = _random_model(POINT_CONFIGS[name]).eval()
    for batch, t_in in [(3, 7), (1, 1), (2, 20)]:
        past = torch.randn(batch, t_in, 12)
        with torch.no_grad():
            assert torch.equal(model(past), _decode_step_loop(model, past))  # PyTorch's forward: the loop itself
            assert (model._point_rollout(past) - _decode_step_loop(model, past)).abs().max() < 1e-5, (batch, t_in)
    assert model._point_rollout(torch.zeros(0, 7, 12)).shape == (0, 5, 12)


@pytest.mark.parametrize("name", ["t2v64_am_rc_bi", "two_layers_attention", "attention_not_residual"])
def test_exported_point_rollout_has_the_gradients_of_the_decode_step_loop(name):
    model = _random_model(POINT_CONFIGS[name], dropout=0.0).train()
    past, target = torch.randn(4, 9, 12), torch.randn(4, 5, 12)
    grads = []
    for forward in (model._point_rollout, lambda x: _decode_step_loop(model, x)):
        model.zero_grad()
        ((forward(past) - target) ** 2).mean().backward()
        grads.append({n: p.grad.clone() for n, p in model.named_parameters()})
    for n in grads[0]:
        torch.testing.assert_close(grads[0][n], grads[1][n], rtol=1e-4, atol=1e-5, msg=n)


def test_state_dict_of_the_chosen_config_is_unchanged():
    # keys and shapes as committed before issue 16 (F = 51, H = 40, Time2Vec 64, input velocity): every
    # trained checkpoint loads
    expected = {
        "time2vec.omega": (65, 102), "time2vec.phi": (65,), "encoder.weight_ih_l0": (120, 167),
        "encoder.weight_hh_l0": (120, 40), "encoder.bias_ih_l0": (120,), "encoder.bias_hh_l0": (120,),
        "encoder.weight_ih_l0_reverse": (120, 167), "encoder.weight_hh_l0_reverse": (120, 40),
        "encoder.bias_ih_l0_reverse": (120,), "encoder.bias_hh_l0_reverse": (120,), "bridge.weight": (40, 80),
        "bridge.bias": (40,), "attention.W_h.weight": (40, 80), "attention.W_s.weight": (40, 40),
        "attention.W_s.bias": (40,), "attention.v.weight": (1, 40), "decoder.0.weight_ih": (120, 131),
        "decoder.0.weight_hh": (120, 40), "decoder.0.bias_ih": (120,), "decoder.0.bias_hh": (120,),
        "head.0.weight": (40, 171), "head.0.bias": (40,), "head.3.weight": (51, 40), "head.3.bias": (51,)}
    model = Seq2SeqForecaster(51, 15, hidden_size=40, time2vec=64, input_velocity=True)
    assert {k: tuple(v.shape) for k, v in model.state_dict().items()} == expected
