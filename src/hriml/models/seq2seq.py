"""Seq2Seq GRU human-pose forecaster with the five modifications of seed paper 000, §III.

The model maps the last ``T_in`` poses ``past`` (B, T_in, F) — F = 3 * joints, metres — to the next
``t_out`` poses (B, t_out, F). The base model is a GRU encoder-decoder (Table 1, "Seq2Seq", 2 layers);
each flag of :class:`Seq2SeqForecaster` switches on one of the paper's modifications:

``residual``       (1) residual connection around each decoder step: y_t = y_{t-1} + g(...), so the
                   decoder predicts the change from the previous pose (Martinez et al. 2017).
``attention``      (2) Bahdanau attention, Eqs. 7-9, feeding the context C_t into the decoder, Eq. 10.
``bidirectional``  (3) Bi-GRU encoder; the decoder's initial state is tanh(Linear([h_fwd; h_bwd])) per
                   layer and the attention reads the 2H-wide encoder states.
``time2vec``       (4) Time2Vec, Eq. 11, applied to each input pose x_t (as the paper does, following its
                   ref. [33]); its k + 1 features are concatenated to x_t before the encoder. 0 = off;
                   Table 1 uses k = 32, 64, 128.
``output="gmm"``   (5) beam search needs a likelihood per step: the head then outputs a diagonal Gaussian
                   mixture (M components) per step, and :meth:`Seq2SeqForecaster.beam_search` keeps the
                   ``beam_width`` most likely sequences of component means. ``output="point"`` (default)
                   is the MSE-trained model of Table 1.

Decoder step, Eq. 10:  s_t = f(y_{t-1}, s_{t-1}, C_t)   f = stacked GRUCells on [y_{t-1}; C_t]
                       y_t = g(y_{t-1}, s_t, C_t)       g = FC head: Linear -> tanh -> Dropout -> Linear
with y_0 = the last observed pose. The decoder always feeds back its own prediction (no teacher
forcing), so training and inference run the same graph.

Written here (the paper's architecture): Time2Vec, Bahdanau attention, the bidirectional-to-decoder
bridge, the decoder loop with residual and mixture heads, the mixture NLL and the beam search.
Taken from torch: ``nn.GRU`` (encoder) and ``nn.GRUCell`` (decoder), Linear, softmax, logsumexp.

Export: ``forward`` is a fixed Python loop over ``t_out`` with no data-dependent control flow, so the
TorchScript exporter (``torch.onnx.export(..., dynamo=False)``) unrolls it into one graph with dynamic
batch and time axes. Beam search runs outside the graph: export :meth:`~Seq2SeqForecaster.encode` and
one :meth:`~Seq2SeqForecaster.decode_step` separately. The ``W h_i`` half of Eq. 7 is projected once
per sequence (``keys``), so a decoder step only projects s_{t-1}.

Run time: at batch 1 an exported forecaster is bound by ONNX Runtime's cost per operator, not by arithmetic,
so the exported point forecast (``output="point"``, while ``torch.onnx.is_in_onnx_export()``) runs the same
maths as the :meth:`~Seq2SeqForecaster.decode_step` loop with fewer operators per step (``_point_rollout``;
measured in ``experiments/runtime/onnx_speed.md``). In PyTorch ``forward`` stays that loop: there
``nn.GRUCell`` is one fused kernel, and the regrouped form below makes a training step slower, not faster.
The linear maps are regrouped by what they read, so that a step multiplies each of y_{t-1}, each layer's
s_t and the head's hidden layer once (one matrix per source, all consumers side by side), the encoder
states' share of the GRU input and of the head (the context C_t enters both linearly) is projected once per
sequence, since sum_i alpha_{t,i} (W h_i) = W C_t, and the residual feedback y_t = y_{t-1} + g is carried
in projected form; the hidden shares of the r / z gates and of the head are added to the rest inside one
Gemm each (ONNX Runtime fuses it with the sigmoid / tanh), and the attention scores form one row. The states
stay one (B, H) tensor per layer and the outputs are concatenated once. The parameters, and so every
checkpoint, are those of the modules above; ONNX Runtime's forecast differs from PyTorch's by round-off
(~1e-7 relative), as before.
"""

from __future__ import annotations

import math

import torch
import torch.nn.functional as F
from torch import Tensor, nn

# clamp range of the mixture log standard deviations (metres): sigma in [~0.9 mm, ~148 m]
LOG_SCALE_MIN = -7.0
LOG_SCALE_MAX = 5.0
_LOG_2PI = math.log(2.0 * math.pi)


class Time2Vec(nn.Module):
    """Eq. 11 in vector form: t2v(x)[0] = w_0 . x + phi_0, t2v(x)[i] = F(w_i . x + phi_i), 1 <= i <= k.

    ``x`` (..., D) -> (..., k + 1). The caller concatenates the result to ``x``. ``omega`` (k + 1, D) and
    ``phi`` (k + 1) are learnable; row 0 is the linear (non-periodic) term.
    """

    def __init__(self, in_features: int, k: int, activation: str = "sin"):
        super().__init__()
        if k < 1:
            raise ValueError(f"Time2Vec: embedding size k must be >= 1, got {k}")
        if activation not in ("sin", "cos"):
            raise ValueError(f"Time2Vec: activation must be 'sin' or 'cos', got {activation!r}")
        self.in_features, self.k, self.activation = in_features, k, activation
        bound = 1.0 / math.sqrt(in_features)
        self.omega = nn.Parameter(torch.empty(k + 1, in_features).uniform_(-bound, bound))
        self.phi = nn.Parameter(torch.empty(k + 1).uniform_(-bound, bound))

    def forward(self, x: Tensor) -> Tensor:
        z = x @ self.omega.t() + self.phi  # omega_i . x + phi_i for all i at once
        periodic = torch.sin(z[..., 1:]) if self.activation == "sin" else torch.cos(z[..., 1:])
        return torch.cat([z[..., :1], periodic], dim=-1)  # Eq. 11


class BahdanauAttention(nn.Module):
    """Additive attention, Eqs. 7-9, with W[h_i; s_{t-1}] split as W_h h_i + W_s s_{t-1}.

    ``project_keys(h)`` computes W_h h_i once per sequence; ``forward`` then only projects s_{t-1}.
    """

    def __init__(self, enc_dim: int, dec_dim: int, attn_dim: int):
        super().__init__()
        self.W_h = nn.Linear(enc_dim, attn_dim, bias=False)
        self.W_s = nn.Linear(dec_dim, attn_dim)  # the one bias of W[h; s]
        self.v = nn.Linear(attn_dim, 1, bias=False)

    def project_keys(self, h: Tensor) -> Tensor:
        """h (B, T, enc_dim) -> keys W_h h_i (B, T, attn_dim); once per sequence, before the decoder loop."""
        return self.W_h(h)

    def forward(self, s_prev: Tensor, h: Tensor, keys: Tensor) -> tuple[Tensor, Tensor]:
        """s_prev (B, dec_dim), h (B, T, enc_dim), keys (B, T, attn_dim) -> C_t (B, enc_dim), alpha (B, T)."""
        e = self.v(torch.tanh(keys + self.W_s(s_prev).unsqueeze(1))).squeeze(-1)  # Eq. 7: e_{t,i}
        alpha = torch.softmax(e, dim=1)  # Eq. 8
        context = torch.bmm(alpha.unsqueeze(1), h).squeeze(1)  # Eq. 9: C_t = sum_i alpha_{t,i} h_i
        return context, alpha


def gaussian_log_likelihood_at_mean(log_scales: Tensor) -> Tensor:
    """log N(mu; mu, diag sigma^2) = -sum_f (log sigma_f + log(2 pi) / 2); log_scales (..., F) -> (...)."""
    return -(log_scales.sum(-1) + 0.5 * _LOG_2PI * log_scales.shape[-1])


def gmm_nll(target: Tensor, logits: Tensor, means: Tensor, log_scales: Tensor) -> Tensor:
    """Mean negative log-likelihood of diagonal Gaussian mixtures.

    target (..., F), logits (..., M), means and log_scales (..., M, F). The log density of each mixture
    (summed over F) is averaged over all leading dimensions (batch, step). log_scales are clamped to
    [LOG_SCALE_MIN, LOG_SCALE_MAX]; the mixture sum uses logsumexp.
    """
    log_scales = log_scales.clamp(LOG_SCALE_MIN, LOG_SCALE_MAX)
    z = (target.unsqueeze(-2) - means) * torch.exp(-log_scales)
    log_n = -0.5 * (z * z).sum(-1) + gaussian_log_likelihood_at_mean(log_scales)  # (..., M)
    log_p = torch.logsumexp(torch.log_softmax(logits, dim=-1) + log_n, dim=-1)
    return -log_p.mean()


def count_parameters(model: nn.Module) -> int:
    """Number of trainable parameters."""
    return sum(p.numel() for p in model.parameters() if p.requires_grad)


class Seq2SeqForecaster(nn.Module):
    """GRU encoder-decoder pose forecaster, past (B, T_in, F) -> future (B, t_out, F); see module docstring.

    ``num_layers`` is shared by encoder and decoder (Table 1: 2 for the base model, 1 for the others).
    ``dropout`` acts on the decoder's fully connected head (0.1 in the paper). ``n_mixtures`` and
    ``beam_width`` are used only with ``output="gmm"``.
    """

    def __init__(
        self,
        n_features: int,
        t_out: int,
        hidden_size: int = 128,
        num_layers: int = 1,
        residual: bool = True,
        bidirectional: bool = True,
        attention: bool = True,
        time2vec: int = 0,
        dropout: float = 0.1,
        output: str = "point",
        n_mixtures: int = 5,
        beam_width: int = 1,
        input_velocity: bool = False,
    ):
        super().__init__()
        if output not in ("point", "gmm"):
            raise ValueError(f"Seq2SeqForecaster: output must be 'point' or 'gmm', got {output!r}")
        for name, value, low in [("n_features", n_features, 1), ("t_out", t_out, 1), ("hidden_size", hidden_size, 1),
                                 ("num_layers", num_layers, 1), ("time2vec", time2vec, 0),
                                 ("n_mixtures", n_mixtures, 1), ("beam_width", beam_width, 1)]:
            if int(value) != value or value < low:
                raise ValueError(f"Seq2SeqForecaster: {name} must be an integer >= {low}, got {value!r}")
        self.n_features, self.t_out, self.hidden_size, self.num_layers = n_features, t_out, hidden_size, num_layers
        self.residual, self.bidirectional, self.use_attention = residual, bidirectional, attention
        self.output, self.n_mixtures, self.beam_width = output, n_mixtures, beam_width
        self.input_velocity = bool(input_velocity)
        H, Fd = hidden_size, n_features
        Fx = 2 * Fd if input_velocity else Fd  # encoder sees [x_t; x_t - x_{t-1}] with input_velocity
        enc_dim = 2 * H if bidirectional else H

        # (4) Time2Vec on the input poses, Eq. 11
        self.time2vec = Time2Vec(Fx, time2vec) if time2vec > 0 else None
        enc_in = Fx + (time2vec + 1 if time2vec > 0 else 0)
        # encoder (torch GRU), (3) optionally bidirectional
        self.encoder = nn.GRU(enc_in, H, num_layers, batch_first=True, bidirectional=bidirectional)
        self.bridge = nn.Linear(2 * H, H) if bidirectional else None  # s_0 = tanh(W [h_fwd; h_bwd] + b)
        # (2) Bahdanau attention, Eqs. 7-9
        self.attention = BahdanauAttention(enc_dim, H, H) if attention else None
        ctx_dim = enc_dim if attention else 0
        # Eq. 10, f: stacked GRUCells on [y_{t-1}; C_t]
        self.decoder = nn.ModuleList(
            [nn.GRUCell(Fd + ctx_dim if layer == 0 else H, H) for layer in range(num_layers)]
        )
        # Eq. 10, g: FC head on [y_{t-1}; s_t; C_t]
        M = n_mixtures
        head_out = Fd if output == "point" else M + 2 * M * Fd  # gmm: logits, means, log-scales
        self.head = nn.Sequential(
            nn.Linear(Fd + H + ctx_dim, H), nn.Tanh(), nn.Dropout(dropout), nn.Linear(H, head_out)
        )
        if residual and output == "point":  # start as the zero-velocity forecaster: output layer at zero
            nn.init.zeros_(self.head[-1].weight)
            nn.init.zeros_(self.head[-1].bias)

    # ----------------------------------------------------------------------------------------------
    def _check_past(self, past: Tensor) -> None:
        if torch.jit.is_tracing() or torch.onnx.is_in_onnx_export():
            return
        if past.dim() != 3 or past.shape[1] < 1 or past.shape[2] != self.n_features:
            raise ValueError(
                f"Seq2SeqForecaster: past must be shaped (batch, T_in >= 1, {self.n_features}), "
                f"got {tuple(past.shape)}"
            )

    def encode(self, past: Tensor) -> tuple[Tensor, Tensor | None, Tensor]:
        """past (B, T_in, F) -> enc_states (B, T_in, E), keys W_h h_i (B, T_in, H) or None, s0 (L, B, H).

        E = 2H with a bidirectional encoder, else H. keys is None without attention.
        """
        enc_states, h_n = self._encode(past)
        keys = self.attention.project_keys(enc_states) if self.attention is not None else None
        return enc_states, keys, self._initial_state(h_n)

    def _encode(self, past: Tensor) -> tuple[Tensor, Tensor]:
        """past (B, T_in, F) -> enc_states (B, T_in, E) and the encoder's last states h_n (L * dirs, B, H)."""
        self._check_past(past)
        if self.input_velocity:  # frame-to-frame differences, 0 for the first frame
            vel = torch.cat([torch.zeros_like(past[:, :1]), past[:, 1:] - past[:, :-1]], dim=1)
            past = torch.cat([past, vel], dim=-1)
        x = past if self.time2vec is None else torch.cat([past, self.time2vec(past)], dim=-1)
        return self.encoder(x)  # h_n (L * dirs, B, H) is ordered (layer, direction)

    def _initial_state(self, h_n: Tensor) -> Tensor:
        """The decoder's s0 (L, B, H) from h_n: per layer tanh(W [h_fwd; h_bwd] + b) with a bidirectional
        encoder, else h_n."""
        if self.bridge is None:
            return h_n
        h_n = h_n.view(self.num_layers, 2, h_n.shape[1], self.hidden_size)
        return torch.tanh(self.bridge(torch.cat([h_n[:, 0], h_n[:, 1]], dim=-1)))

    def _layer_states(self, h_n: Tensor) -> list[Tensor]:
        """The decoder's initial state as one (B, H) tensor per layer."""
        s0 = self._initial_state(h_n)
        return [s0[layer] for layer in range(self.num_layers)]

    def decode_step(self, y_prev: Tensor, s_prev: Tensor, enc_states: Tensor, keys: Tensor | None):
        """One decoder step, Eq. 10. y_prev (B, F), s_prev (L, B, H) -> (out, s_t (L, B, H)).

        out is y_t (B, F) for ``output="point"``; for ``"gmm"`` the tuple (logits (B, M),
        means (B, M, F), log_scales (B, M, F)), means absolute (the residual y_{t-1} already added).
        """
        if self.attention is not None:
            context, _ = self.attention(s_prev[-1], enc_states, keys)  # Eqs. 7-9 on s_{t-1} (top layer)
            inp = torch.cat([y_prev, context], dim=-1)
        else:
            context, inp = None, y_prev
        states = []
        for layer, cell in enumerate(self.decoder):  # s_t = f(y_{t-1}, s_{t-1}, C_t)
            inp = cell(inp, s_prev[layer])
            states.append(inp)
        s = torch.stack(states, dim=0)
        head_in = [y_prev, inp] if context is None else [y_prev, inp, context]
        out = self.head(torch.cat(head_in, dim=-1))  # y_t = g(y_{t-1}, s_t, C_t)
        if self.output == "point":
            return (y_prev + out if self.residual else out), s
        B, M, Fd = out.shape[0], self.n_mixtures, self.n_features
        logits = out[:, :M]
        means = out[:, M:M + M * Fd].reshape(B, M, Fd)
        log_scales = out[:, M + M * Fd:].reshape(B, M, Fd).clamp(LOG_SCALE_MIN, LOG_SCALE_MAX)
        if self.residual:
            means = y_prev.unsqueeze(1) + means  # (1) residual: components predict the change
        return (logits, means, log_scales), s

    @staticmethod
    def mixture_mean(logits: Tensor, means: Tensor) -> Tensor:
        """E[y] = sum_m pi_m mu_m; logits (B, M), means (B, M, F) -> (B, F)."""
        return (torch.softmax(logits, dim=-1).unsqueeze(-1) * means).sum(-2)

    @staticmethod
    def component_log_likelihood(logits: Tensor, log_scales: Tensor) -> Tensor:
        """Score of choosing component m: log pi_m + log N(mu_m; mu_m, sigma_m); -> (B, M)."""
        return torch.log_softmax(logits, dim=-1) + gaussian_log_likelihood_at_mean(log_scales)

    def _rollout(self, past: Tensor, keep_dist: bool):
        enc_states, keys, s = self.encode(past)
        y = past[:, -1]  # y_0: the last observed pose
        ys, dists = [], []
        for _ in range(self.t_out):  # fixed length: unrolled by the ONNX exporter
            out, s = self.decode_step(y, s, enc_states, keys)
            if self.output == "point":
                y = out
            else:
                y = self.mixture_mean(out[0], out[1])  # differentiable point forecast fed back
                if keep_dist:
                    dists.append(out)
            ys.append(y)
        return torch.stack(ys, dim=1), dists

    def forward(self, past: Tensor) -> Tensor:
        """Point forecast: past (B, T_in, F) -> future (B, t_out, F) (the mixture mean for ``gmm``)."""
        if self.output == "point" and torch.onnx.is_in_onnx_export():
            return self._point_rollout(past)  # the same maths in fewer ONNX operators (module docstring)
        return self._rollout(past, keep_dist=False)[0]

    # ---- the point forecast with fewer operators per step (module docstring, "Run time") ----------------------
    def _regrouped_weights(self) -> dict:
        """The decoder's linear maps regrouped by the tensor they read (F.linear layout, out x in).

        ``y``: y_{t-1} -> u = [layer-0 GRU input (3H) | head (H) | y_{t-1} itself (F)], biases included (the
        hidden biases of the r and z gates too: they are only ever added to the input's);
        ``enc``: encoder states -> the same slots (the context's share, no bias; attention only);
        ``state[l]``: s_t of layer l -> [W_hn s_t + b_hn (H) | the next layer's input projection (3H), or on
        top the attention's W_s s_t + b_s (H)], with the split sizes;
        ``rz[l]``: s_{t-1} -> the r and z gates' share (2H), added to the input's inside one Gemm;
        ``head``: s_t of the top layer -> the head's share (H), likewise; ``out``: the head's hidden layer ->
        its output g (F) in u's slots (g projected as y is, then g itself).
        """
        H, Fd, L = self.hidden_size, self.n_features, self.num_layers
        cell0, fc1, fc2 = self.decoder[0], self.head[0], self.head[-1]
        eye = torch.eye(Fd, dtype=fc1.weight.dtype, device=fc1.weight.device)
        y_proj = torch.cat([cell0.weight_ih[:, :Fd], fc1.weight[:, :Fd]], 0)  # (4H, F)
        y_bias = torch.cat([self._input_bias(0), fc1.bias, fc1.bias.new_zeros(Fd)])
        w = {"y": (torch.cat([y_proj, eye], 0), y_bias)}
        if self.attention is not None:
            w["enc"] = torch.cat([cell0.weight_ih[:, Fd:], fc1.weight[:, Fd + H:],
                                  fc1.weight.new_zeros(Fd, cell0.weight_ih.shape[1] - Fd)], 0)
        w["state"] = [self._state_weights(layer) for layer in range(L)]
        w["rz"] = [cell.weight_hh[:2 * H] for cell in self.decoder]
        w["head"] = fc1.weight[:, Fd:Fd + H]
        out_w = torch.cat([y_proj @ fc2.weight, fc2.weight], 0)  # (4H + F, H)
        out_b = torch.cat([y_proj @ fc2.bias, fc2.bias])
        w["out"] = (out_w, out_b if self.residual else out_b + y_bias)
        return w

    def _input_bias(self, layer: int) -> Tensor:
        """b_ih of ``layer`` with b_hr and b_hz added to its r and z gates (3H)."""
        cell = self.decoder[layer]
        return cell.bias_ih + torch.cat([cell.bias_hh[:2 * self.hidden_size], cell.bias_hh.new_zeros(self.hidden_size)])

    def _state_weights(self, layer: int) -> tuple[Tensor, Tensor, list[int]]:
        """``(weight, bias, split sizes)`` of ``_regrouped_weights``' ``state[layer]``."""
        H = self.hidden_size
        cell = self.decoder[layer]
        parts, biases = [cell.weight_hh[2 * H:]], [cell.bias_hh[2 * H:]]
        if layer < self.num_layers - 1:
            parts, biases = parts + [self.decoder[layer + 1].weight_ih], biases + [self._input_bias(layer + 1)]
            return torch.cat(parts, 0), torch.cat(biases), [H, 2 * H, H]
        if self.attention is None:
            return parts[0], biases[0], [H]
        return torch.cat(parts + [self.attention.W_s.weight], 0), torch.cat(biases + [self.attention.W_s.bias]), [H, H]

    def _gru_update(self, w: dict, layer: int, gi_rz: Tensor, gi_n: Tensor, gh_n: Tensor, s: Tensor) -> Tensor:
        """nn.GRUCell's update of ``layer`` from its input projection (gi, biases included) and the candidate's
        hidden share gh_n = W_hn s + b_hn: r, z = sigmoid(gi_rz + W_h{r,z} s), n = tanh(gi_n + r gh_n),
        s' = (1 - z) n + z s, written n + z (s - n)."""
        r, z = torch.sigmoid(torch.addmm(gi_rz, s, w["rz"][layer].t())).split([self.hidden_size] * 2, dim=-1)
        n = torch.tanh(gi_n + r * gh_n)
        return n + z * (s - n)

    def _point_rollout(self, past: Tensor) -> Tensor:
        """The exported ``forward`` of ``output="point"``: the maths of ``decode_step`` looped ``t_out`` times,
        regrouped (``_regrouped_weights``) so that a step has few ONNX operators; (B, T_in, F) -> (B, t_out, F)."""
        w = self._regrouped_weights()
        ctx, u, s, q = self._point_start(w, past)
        us = []
        for _ in range(self.t_out):  # fixed length: unrolled by the ONNX exporter
            u, s, q = self._point_step(w, ctx, u, s, q)
            us.append(u)
        return self._point_outputs(us, past.shape[0])

    def _point_start(self, w: dict, past: Tensor):
        """The loop's inputs: ``ctx`` (``_attention_start``, or None), u (B, 4H + F) of y_0 (the last observed
        pose), and per layer s_0 (B, H) and its projection q_0 (``state`` of ``_regrouped_weights``)."""
        enc_states, h_n = self._encode(past)
        s = self._layer_states(h_n)
        q = [F.linear(s[layer], *w["state"][layer][:2]) for layer in range(self.num_layers)]
        ctx = self._attention_start(w, enc_states) if self.attention is not None else None
        return ctx, F.linear(past[:, -1], *w["y"]), s, q

    def _point_step(self, w: dict, ctx, u: Tensor, s: list[Tensor], q: list[Tensor]):
        """One decoder step, Eq. 10, on the regrouped weights: (u, s, q) of step t-1 -> those of step t."""
        H, Fd, L = self.hidden_size, self.n_features, self.num_layers
        parts = [q[layer].split(w["state"][layer][2], dim=-1) for layer in range(L)]
        a = u if ctx is None else u + self._attention_context(ctx, parts[-1][1])  # Eqs. 7-9 on s_{t-1}
        gi_rz, gi_n, head_in, _ = a.split([2 * H, H, H, Fd], dim=-1)
        s, q = list(s), list(q)
        for layer in range(L):  # s_t = f(y_{t-1}, s_{t-1}, C_t)
            s[layer] = self._gru_update(w, layer, gi_rz, gi_n, parts[layer][0], s[layer])
            q[layer] = F.linear(s[layer], *w["state"][layer][:2])
            if layer < L - 1:
                gi_rz, gi_n = q[layer].split(w["state"][layer][2], dim=-1)[1:]
        hidden = self.head[2](torch.tanh(torch.addmm(head_in, s[-1], w["head"].t())))  # dropout included
        g = F.linear(hidden, *w["out"])  # y_t = g(y_{t-1}, s_t, C_t) [+ y_{t-1}], with its projections
        return (u + g if self.residual else g), s, q

    def _point_outputs(self, us: list[Tensor], batch: int) -> Tensor:
        """The forecast (B, t_out, F): the y slot of every step's u, concatenated once."""
        width = 4 * self.hidden_size + self.n_features
        return torch.cat(us, dim=1).view(batch, len(us), width)[..., 4 * self.hidden_size:]

    def _attention_start(self, w: dict, enc_states: Tensor) -> tuple[Tensor, Tensor]:
        """Once per sequence: the keys W_h h_i transposed (B, H, T) and the encoder states projected into u's
        slots (B, T, 4H + F): sum_i alpha_{t,i} (W h_i) is the context's share W C_t, Eq. 9."""
        return self.attention.project_keys(enc_states).transpose(1, 2), F.linear(enc_states, w["enc"])

    def _attention_context(self, ctx: tuple[Tensor, Tensor], att: Tensor) -> Tensor:
        """W C_t in u's slots (B, 4H + F) from ``att`` = W_s s_{t-1} + b_s (B, H): the scores e_{t,i} of Eq. 7 as
        one row (B, 1, T), so that the softmax of Eq. 8 runs on the last axis."""
        keys_t, enc_proj = ctx
        alpha = torch.softmax(self.attention.v.weight @ torch.tanh(keys_t + att.unsqueeze(-1)), dim=-1)
        return (alpha @ enc_proj).squeeze(1)

    def forward_with_dist(self, past: Tensor) -> tuple[Tensor, dict[str, Tensor]]:
        """``gmm`` only: point forecast (B, t_out, F) and the per-step mixtures for :func:`gmm_nll`.

        dict keys: logits (B, t_out, M), means (B, t_out, M, F), log_scales (B, t_out, M, F).
        """
        self._require_gmm("forward_with_dist")
        y, dists = self._rollout(past, keep_dist=True)
        logits, means, log_scales = (torch.stack(parts, dim=1) for parts in zip(*dists))
        return y, {"logits": logits, "means": means, "log_scales": log_scales}

    def _require_gmm(self, what: str) -> None:
        if self.output != "gmm":
            raise ValueError(f"Seq2SeqForecaster.{what} needs output='gmm' (a likelihood per step), "
                             f"this model has output={self.output!r}")

    @torch.no_grad()
    def greedy_decode(self, past: Tensor) -> Tensor:
        """``gmm`` only: at each step feed back the mean of the most likely component -> (B, t_out, F).

        Call ``model.eval()`` first for a deterministic result (the head has dropout).
        """
        self._require_gmm("greedy_decode")
        enc_states, keys, s = self.encode(past)
        y = past[:, -1]
        rows = torch.arange(past.shape[0], device=past.device)
        ys = []
        for _ in range(self.t_out):
            (logits, means, log_scales), s = self.decode_step(y, s, enc_states, keys)
            m = self.component_log_likelihood(logits, log_scales).argmax(dim=-1)
            y = means[rows, m]
            ys.append(y)
        return torch.stack(ys, dim=1)

    @torch.no_grad()
    def beam_search(self, past: Tensor, beam_width: int | None = None, top_k: int = 1) -> tuple[Tensor, Tensor]:
        """(5) Beam search over the sequence of mixture components, ``gmm`` only.

        Each beam expands into its M component means, scored by the cumulative
        sum_t [log pi_m + log N(mu_m; mu_m, sigma_m)]; the ``beam_width`` best are kept, vectorised over
        batch x beams. Returns trajectories (B, top_k, t_out, F) and their scores (B, top_k), best first.
        Width 1 equals :meth:`greedy_decode`. Call ``model.eval()`` first.
        """
        self._require_gmm("beam_search")
        K = self.beam_width if beam_width is None else beam_width
        M, Fd, T = self.n_mixtures, self.n_features, self.t_out
        n_final = min(K, M ** T)
        if K < 1 or not 1 <= top_k <= n_final:
            raise ValueError(f"beam_search: need beam_width >= 1 and 1 <= top_k <= min(beam_width, M**t_out) "
                             f"= {n_final}, got beam_width={K}, top_k={top_k}")
        enc_states, keys, s = self.encode(past)
        B = past.shape[0]
        y = past[:, -1]  # (B * n, F) with n live beams per sequence, n = 1 at the start
        score = past.new_zeros(B, 1)
        offsets = torch.arange(B, device=past.device).unsqueeze(1)  # (B, 1)
        encoded = {1: (enc_states, keys)}  # encoder outputs repeated per live-beam count
        parents, choices = [], []
        n = 1
        for _ in range(T):
            if n not in encoded:
                encoded[n] = (enc_states.repeat_interleave(n, dim=0),
                              None if keys is None else keys.repeat_interleave(n, dim=0))
            (logits, means, log_scales), s = self.decode_step(y, s, *encoded[n])
            step = self.component_log_likelihood(logits, log_scales).view(B, n, M)
            n_new = min(K, n * M)
            score, idx = (score.unsqueeze(-1) + step).view(B, n * M).topk(n_new, dim=1)  # sorted, best first
            parent, m = idx // M, idx % M  # (B, n_new)
            y = means.view(B, n, M, Fd)[offsets, parent, m]  # (B, n_new, F)
            s = s[:, (offsets * n + parent).reshape(-1)]
            parents.append(parent)
            choices.append(y)
            y = y.reshape(B * n_new, Fd)
            n = n_new
        # backtrack the top_k beams through the parent pointers
        beam = torch.arange(top_k, device=past.device).expand(B, top_k)
        traj = []
        for t in reversed(range(T)):
            traj.append(choices[t].gather(1, beam.unsqueeze(-1).expand(B, top_k, Fd)))
            beam = parents[t].gather(1, beam)
        return torch.stack(traj[::-1], dim=2), score[:, :top_k]
