"""Operators per decoder step: the chosen forecaster on ONNX Runtime, one graph per idea of issue 16 (item 5).

The chosen forecaster (``seq2seq_t2v64``, the seed's Table 1 row) at the 1 s horizon (15 decoder steps, unrolled in
the exported graph) is bound at batch 1 by ONNX Runtime's cost per operator. This benchmark builds one forecaster
graph per idea: the first four rows each add an idea to the row before, the last two try one on the network now:

``before``     the committed network: :meth:`~hriml.models.seq2seq.Seq2SeqForecaster.decode_step` looped, the
               states stacked and gathered every step, the outputs stacked (the network before issue 16);
``unstacked``  + fewer reshapes / concats per step: one (B, H) state per layer, outputs concatenated once;
``fused``      + fused projections: y_{t-1}, each s_t and the head's hidden layer multiplied once per step (one
               matrix per source, every consumer side by side), the encoder states' share of the GRU input and of
               the head projected once per sequence, outside the loop, the hidden shares of the r / z gates and of
               the head added inside their Gemm (which ORT fuses with the sigmoid / tanh); the attention scores
               still a column (B, T, 1) as committed;
``row``        + the attention scores as one row (B, 1, T), softmax on the last axis: the network's ``forward`` now;
``encoder``    tried on the network now: the encoder with fewer operators (velocity as a shifted copy, the bridge's
               directions side by side by a transpose); not kept, it saves 9 nodes and no time;
``loop``       tried on the network now: its decoder step in an ONNX ``Loop`` instead of unrolled 15 times.

The idea "Time2Vec of all output steps outside the loop" has no graph: the decoder runs no Time2Vec; the encoder's
(Eq. 11 on the input poses) runs once for all input frames, one ``Sin`` node in the whole graph.

Every graph is checked against the committed forward in PyTorch (largest difference in metres) and timed with the
bare ``InferenceSession.run`` at batch 1, one thread, side by side with ``before`` in the same process, calls
interleaved (A B A B ...), p50 and p90 of each and the ratio p50 / p50(before); a last pair times
``Predictor.predict`` (input checks included, the figure of ``latency.md``) of ``before`` and the network now.
Results: ``onnx_speed.{csv,md}`` (``--out``). Pin it to one core for steadier figures::

    taskset -c 1 hriml-bench onnx-speed                        # fresh weights of the config
    taskset -c 1 hriml-bench onnx-speed --checkpoint <best.ckpt> --calls 2000
"""

from __future__ import annotations

import argparse
import copy
import os
import shlex
import sys
import tempfile
import time
import types
from pathlib import Path

import numpy as np
import pandas as pd
import torch
import torch.nn.functional as F
from torch import nn

from hriml.bench.forecast import _row_checkpoint
from hriml.files import atomic_write_text
from hriml.machine import cpu_model
from hriml.onnx_sessions import open_session
from hriml.runtime.export import export_graph, export_onnx, forecaster_graph, ort_optimized, parity_poses
from hriml.runtime.predictor import load_predictor
from hriml.training.checkpoint import load_forecast_module
from hriml.training.metrics import horizon_frame

IDEAS = {
    "before": "committed network: decode_step looped, states stacked / gathered per step (timed beside itself)",
    "unstacked": "+ fewer reshapes / concats per step (a state per layer, outputs concatenated once)",
    "fused": "+ fused projections (a matrix per source per step, the encoder's share once, Gemm + activation)",
    "row": "+ attention scores as one row (softmax on the last axis): the network's forward now",
    "encoder": "tried on the network now: encoder with fewer operators (velocity, bridge); not kept",
    "loop": "tried on the network now: its decoder step in an ONNX Loop instead of unrolled",
}


# --------------------------------------------------------------------------------------------------------
# the committed decoder, re-stated for the rows before the ideas that replaced it, and the ideas not kept

def _fewer_ops_encode(self, past):
    """``Seq2SeqForecaster._encode`` with the velocity as past minus its copy shifted by one frame (x - x = 0 for
    the first frame): no zeros built from the input's shape."""
    self._check_past(past)
    if self.input_velocity:
        past = torch.cat([past, past - torch.cat([past[:, :1], past[:, :-1]], dim=1)], dim=-1)
    return self.encoder(past if self.time2vec is None else torch.cat([past, self.time2vec(past)], dim=-1))


def _fewer_ops_layer_states(self, h_n):
    """``Seq2SeqForecaster._layer_states`` with a layer's two directions side by side by a transpose (B, 2H) and the
    bridge as one Gemm + tanh per layer: no reshape built from h_n's shape, no gathers."""
    if self.bridge is None:
        return [h_n[layer] for layer in range(self.num_layers)]
    pairs = [h_n[2 * layer:2 * layer + 2] if self.num_layers > 1 else h_n for layer in range(self.num_layers)]
    return [torch.tanh(self.bridge(pair.transpose(0, 1).flatten(1))) for pair in pairs]


def _stepwise_forward(self, past):
    """The committed point forecast, also when exported: ``decode_step`` looped, the states (L, B, H) stacked each
    step (PyTorch's ``forward``)."""
    return self._rollout(past, keep_dist=False)[0]


def _unstacked_forward(self, past):
    """The committed maths (attention module, GRUCells on [y; C], head on [y; s; C]) with a state per layer and the
    outputs concatenated once."""
    enc_states, keys, s0 = self.encode(past)
    s, y, ys = [s0[layer] for layer in range(self.num_layers)], past[:, -1], []
    for _ in range(self.t_out):
        ctx = self.attention(s[-1], enc_states, keys)[0] if self.attention is not None else None
        inp = y if ctx is None else torch.cat([y, ctx], dim=-1)
        for layer, cell in enumerate(self.decoder):
            inp = s[layer] = cell(inp, s[layer])
        out = self.head(torch.cat([y, inp] + ([] if ctx is None else [ctx]), dim=-1))
        y = y + out if self.residual else out
        ys.append(y)
    return torch.cat(ys, dim=1).view(past.shape[0], self.t_out, self.n_features)


def _column_attention_start(self, w, enc_states):
    """``_attention_start`` with the keys (B, T, H) as the committed attention has them."""
    return self.attention.project_keys(enc_states), F.linear(enc_states, w["enc"])


def _column_attention_context(self, ctx, att):
    """``_attention_context`` with the scores as a column (B, T, 1), softmax over axis 1, as committed."""
    keys, enc_proj = ctx
    alpha = torch.softmax(torch.tanh(keys + att.unsqueeze(1)) @ self.attention.v.weight.t(), dim=1)
    return (alpha.transpose(1, 2) @ enc_proj).squeeze(1)


def _variant(fc: nn.Module, idea: str) -> nn.Module:
    """A copy of the forecaster ``fc`` whose network runs as it does at ``idea`` (module docstring)."""
    fc = copy.deepcopy(fc).eval()
    rebind = {"before": {"forward": _stepwise_forward},
              "unstacked": {"forward": _unstacked_forward},
              "fused": {"_attention_start": _column_attention_start,
                        "_attention_context": _column_attention_context},
              "encoder": {"_encode": _fewer_ops_encode, "_layer_states": _fewer_ops_layer_states}}.get(idea, {})
    for name, fn in rebind.items():  # row, loop: the network as it is
        setattr(fc.net, name, types.MethodType(fn, fc.net))
    return fc


# --------------------------------------------------------------------------------------------------------
# the decoder step in an ONNX Loop: three traced pieces composed around a Loop node

class _LoopStart(nn.Module):
    """``past -> u, s_l, q_l (per layer), keys_t, enc_proj, origin, rot``: body frame and ``_point_start``."""

    def __init__(self, fc: nn.Module):
        super().__init__()
        self.fc = fc

    def forward(self, past):
        b, t, j, _ = past.shape
        x, origin, rot = self.fc.to_body(past)
        net = self.fc.net
        ctx, u, s, q = net._point_start(net._regrouped_weights(), x.reshape(b, t, j * 3))
        return (u, *s, *q, *ctx, origin, rot)


class _LoopStep(nn.Module):
    """One ``_point_step``: ``u, s_l.., q_l.., keys_t, enc_proj -> u, s_l.., q_l..``."""

    def __init__(self, net: nn.Module):
        super().__init__()
        self.net = net

    def forward(self, u, *rest):
        layers = self.net.num_layers
        s, q, ctx = list(rest[:layers]), list(rest[layers:2 * layers]), tuple(rest[2 * layers:])
        u, s, q = self.net._point_step(self.net._regrouped_weights(), ctx, u, s, q)
        return (u, *s, *q)


class _LoopEnd(nn.Module):
    """``scan (t_out, B, 4H + F), origin, rot -> future``: the y slots, out of the body frame."""

    def __init__(self, fc: nn.Module):
        super().__init__()
        self.fc = fc

    def forward(self, scan, origin, rot):
        y = scan.transpose(0, 1)[..., 4 * self.fc.net.hidden_size:]
        return self.fc.from_body(y.reshape(scan.shape[1], scan.shape[0], self.fc.n_joints, 3), origin, rot)


def _loop_pieces(fc: nn.Module, fps: float, opset: int) -> tuple[bytes, bytes, bytes, list[str]]:
    """The start, step and end graphs of :func:`loop_graph` and the loop-carried names."""
    net, layers = fc.net, fc.net.num_layers
    ex = torch.from_numpy(parity_poses(fc.layout, fps, 2, fc.t_in, seed=99))
    carried = ["u", *(f"s{i}" for i in range(layers)), *(f"q{i}" for i in range(layers))]
    rows = {name: {0: "batch"} for name in carried + ["origin", "rot"]}
    ctx_axes = {"keys_t": {0: "batch", 2: "time"}, "enc_proj": {0: "batch", 1: "time"}}
    with torch.no_grad():
        outs = _LoopStart(fc)(ex)
        state, scan = outs[:len(carried)], []
        for _ in range(net.t_out):
            state = _LoopStep(net)(*state, *outs[len(carried):len(carried) + 2])
            scan.append(state[0])
    start = export_graph(_LoopStart(fc), (ex,), ["past"], carried + ["keys_t", "enc_proj", "origin", "rot"],
                         {"past": {0: "batch", 1: "time"}, **rows, **ctx_axes}, opset)
    step_axes = {**{f"{n}_in": {0: "batch"} for n in carried}, **{f"{n}_out": {0: "batch"} for n in carried}}
    step = export_graph(_LoopStep(net), tuple(outs[:len(carried) + 2]), [f"{n}_in" for n in carried] +
                        ["keys_t", "enc_proj"], [f"{n}_out" for n in carried], {**step_axes, **ctx_axes}, opset)
    end = export_graph(_LoopEnd(fc), (torch.stack(scan), outs[-2], outs[-1]), ["scan", "origin", "rot"], ["future"],
                       {"scan": {1: "batch"}, "origin": {0: "batch"}, "rot": {0: "batch"}, "future": {0: "batch"}},
                       opset)
    return start, step, end, carried


def loop_graph(fc: nn.Module, fps: float, opset: int = 17) -> bytes:
    """The forecaster with the network's decoder step (attention models) in an ONNX ``Loop`` of ``t_out`` trips:
    the body frame and ``_point_start``, a Loop over one traced ``_point_step`` (keys and projected encoder states
    read from the outer scope), the y slots of the scanned u out of the body frame."""
    import onnx  # heavy optional dependency: graph surgery only
    from onnx import TensorProto, compose, helper  # as above

    start_b, step_b, end_b, carried = _loop_pieces(fc, fps, opset)
    start, step = onnx.load_from_string(start_b), compose.add_prefix(onnx.load_from_string(step_b), "step/")
    end = compose.add_prefix(onnx.load_from_string(end_b), "end/")
    outer = {"step/keys_t": "keys_t", "step/enc_proj": "enc_proj", "end/scan": "scan", "end/origin": "origin",
             "end/rot": "rot", "end/future": "future"}
    for node in [*step.graph.node, *end.graph.node]:
        node.input[:] = [outer.get(n, n) for n in node.input]
        node.output[:] = [outer.get(n, n) for n in node.output]
    g = step.graph
    body = helper.make_graph(
        list(g.node) + [helper.make_node("Identity", ["cond_in"], ["cond_out"]),
                        helper.make_node("Identity", ["step/u_out"], ["scan_u"])], "decoder_step",
        [helper.make_tensor_value_info("iter", TensorProto.INT64, []),
         helper.make_tensor_value_info("cond_in", TensorProto.BOOL, []),
         *[i for i in g.input if i.name.startswith("step/") and i.name.endswith("_in")]],
        [helper.make_tensor_value_info("cond_out", TensorProto.BOOL, []), *g.output,
         helper.make_tensor_value_info("scan_u", TensorProto.FLOAT, ["batch", "width"])], list(g.initializer))
    loop = helper.make_node("Loop", ["trips", "go", *carried], [f"{n}_last" for n in carried] + ["scan"], body=body)
    consts = [helper.make_tensor("trips", TensorProto.INT64, [], [fc.t_out]),
              helper.make_tensor("go", TensorProto.BOOL, [], [True])]
    graph = helper.make_graph([*start.graph.node, loop, *end.graph.node], "forecaster_loop", list(start.graph.input),
                              [helper.make_tensor_value_info("future", TensorProto.FLOAT,
                                                             ["batch", fc.t_out, fc.n_joints, 3])],
                              [*start.graph.initializer, *end.graph.initializer, *consts])
    model = helper.make_model(graph, opset_imports=list(start.opset_import))
    model.ir_version = start.ir_version
    onnx.checker.check_model(model)
    return model.SerializeToString()


# --------------------------------------------------------------------------------------------------------
# measuring

def interleaved_ms(fns, x, calls: int, warmup: int) -> np.ndarray:
    """``(len(fns), calls)`` latencies (ms) of each ``fn(x)``, called in turn (A B A B ...) after ``warmup``
    rounds, so that a busy machine slows every graph alike."""
    for _ in range(warmup):
        for fn in fns:
            fn(x)
    out = np.empty((len(fns), calls))
    for i in range(calls):
        for k, fn in enumerate(fns):
            t0 = time.perf_counter()
            fn(x)
            out[k, i] = (time.perf_counter() - t0) * 1000.0
    return out


def _runner(model_bytes: bytes):
    """``x -> InferenceSession.run`` at one intra-op thread with the library's session options."""
    session = open_session(model_bytes, threads=1)
    return lambda x: session.run(["future"], {"past": x})[0]


def _max_diff(run, reference: nn.Module, fc: nn.Module, fps: float) -> float:
    """Largest |ORT - committed PyTorch forward| (m) over batch 1 and 3 and the lengths t_in and t_in + 7."""
    worst = 0.0
    for batch, length in ((1, fc.t_in), (3, fc.t_in + 7)):
        x = parity_poses(fc.layout, fps, batch, length, seed=length)
        with torch.no_grad():
            ref = reference(torch.from_numpy(x)).numpy()
        worst = max(worst, float(np.abs(run(x).astype(np.float64) - ref).max()))
    return worst


def _graphs(fc: nn.Module, fps: float) -> dict[str, bytes]:
    """The graph of every idea (module docstring); ``loop`` only for attention models."""
    graphs = {idea: forecaster_graph(_variant(fc, idea), fps) for idea in IDEAS if idea != "loop"}
    if fc.net.attention is not None:
        graphs["loop"] = loop_graph(fc, fps)
    return graphs


def _rows(fc: nn.Module, fps: float, calls: int, warmup: int, progress) -> list[dict]:
    """One record per idea: node counts, difference to the committed forward, p50 / p90 beside ``before``."""
    graphs = _graphs(fc, fps)
    reference = fc  # in PyTorch the forward is the committed decode_step loop
    x1 = parity_poses(fc.layout, fps, 1, fc.t_in)
    runs = {idea: _runner(b) for idea, b in graphs.items()}
    records = []
    for idea, b in graphs.items():
        lat = interleaved_ms([runs["before"], runs[idea]], x1, calls, warmup)
        rec = {"idea": idea, "what": IDEAS[idea], "steps": fc.t_out, "onnx_nodes": _nodes_run(_onnx(b), fc.t_out),
               "onnx_nodes_ort": _nodes_run(ort_optimized(b), fc.t_out),
               "max_abs_vs_committed_m": _max_diff(runs[idea], reference, fc, fps),
               "before_p50_ms": float(np.median(lat[0])), "p50_ms": float(np.median(lat[1])),
               "p90_ms": float(np.percentile(lat[1], 90))}
        rec["ratio"] = rec["p50_ms"] / rec["before_p50_ms"]
        records.append(rec)
        progress(f"{idea:10s} {rec['onnx_nodes_ort']:4d} nodes  {rec['p50_ms']:.3f} ms p50 beside "
                 f"{rec['before_p50_ms']:.3f} ms: ratio {rec['ratio']:.3f}")
    return records


def _nodes_run(model, trips: int) -> int:
    """Nodes one call runs: a ``Loop`` node counts itself and ``trips`` times its body."""
    return sum(1 + (trips * len(n.attribute[0].g.node) if n.op_type == "Loop" else 0) for n in model.graph.node)


def _onnx(model_bytes: bytes):
    import onnx  # heavy optional dependency: node counts only

    return onnx.load_from_string(model_bytes)


def _predict_row(ckpt: Path, before: bytes, fps: float, calls: int, warmup: int, folder: Path) -> dict:
    """``Predictor.predict`` of ``before`` and of the network now (both files carry the export's metadata),
    interleaved at batch 1, one thread."""
    report = export_onnx(ckpt, folder / "now.onnx", log_to_mlflow=False)
    model = _onnx(report.path.read_bytes())
    model.graph.CopyFrom(_onnx(before).graph)
    (folder / "before.onnx").write_bytes(model.SerializeToString())
    preds = [load_predictor(folder / "before.onnx", threads=1), load_predictor(report.path, threads=1)]
    x = parity_poses(preds[1].layout, fps, 1, preds[1].t_in)[0]
    lat = interleaved_ms([p.predict for p in preds], x, calls, warmup)
    rec = {"idea": "predict", "what": "Predictor.predict, input checks included: before vs the network now",
           "steps": preds[1].t_out, "onnx_nodes": report.nodes["forecaster"],
           "onnx_nodes_ort": report.nodes_ort["forecaster"],
           "max_abs_vs_committed_m": float("nan"), "before_p50_ms": float(np.median(lat[0])),
           "p50_ms": float(np.median(lat[1])), "p90_ms": float(np.percentile(lat[1], 90))}
    rec["ratio"] = rec["p50_ms"] / rec["before_p50_ms"]
    return rec


def _fresh_checkpoint(folder: Path) -> Path:
    """Fresh weights of ``seq2seq_t2v64`` at the 1 s horizon, the head's output layer drawn at random (std 0.02)
    instead of zero, so that the forecast moves and the differences to the committed forward mean something."""
    path = _row_checkpoint("seq2seq_t2v64", horizon_frame(1000, 15.0), folder, None)
    module = load_forecast_module(path)
    torch.manual_seed(0)
    nn.init.normal_(module.forecaster.net.head[-1].weight, std=0.02)
    torch.save({"state_dict": module.state_dict(), "hyper_parameters": dict(module.hparams)}, path)
    return path


def bench_onnx_speed(ckpt: Path | None = None, calls: int = 2000, warmup: int = 200, progress=print) -> pd.DataFrame:
    """Every idea's graph of ``ckpt`` (default: fresh weights of ``seq2seq_t2v64`` at the 1 s horizon) against
    ``before``, then the ``Predictor.predict`` pair; one DataFrame row each (module docstring)."""
    with tempfile.TemporaryDirectory(prefix="hriml-onnx-speed-") as tmp:
        tmp = Path(tmp)
        ckpt = _fresh_checkpoint(tmp) if ckpt is None else ckpt
        module = load_forecast_module(ckpt)
        fc, fps = module.forecaster.eval(), float(module.hparams["fps"])
        if getattr(fc.net, "output", None) != "point":
            raise ValueError(f"{ckpt}: onnx-speed times point-forecast Seq2Seq models, not {type(fc.net).__name__} "
                             f"with output {getattr(fc.net, 'output', None)!r}")
        threads = torch.get_num_threads()
        torch.set_num_threads(1)
        try:
            records = _rows(fc, fps, calls, warmup, progress)
            records.append(_predict_row(ckpt, forecaster_graph(_variant(fc, "before"), fps), fps, calls, warmup, tmp))
        finally:
            torch.set_num_threads(threads)
        progress(f"predict    {records[-1]['p50_ms']:.3f} ms p50 beside {records[-1]['before_p50_ms']:.3f} ms: "
                 f"ratio {records[-1]['ratio']:.3f}")
    return pd.DataFrame(records)


def write_tables(df: pd.DataFrame, out: Path, meta: dict) -> None:
    """``onnx_speed.csv`` and ``onnx_speed.md`` (the command, the machine, the table) in ``out``."""
    out.mkdir(parents=True, exist_ok=True)
    atomic_write_text(out / "onnx_speed.csv", df.to_csv(index=False))
    show = df.copy()
    for c in show.columns:
        if show[c].dtype.kind == "f":
            show[c] = show[c].map(lambda v: "" if np.isnan(v) else f"{v:.4g}")
    last = df.iloc[-1]
    md = ["# The chosen forecaster on ONNX Runtime: operators per decoder step, one graph per idea", "",
          f"Regenerate: `{meta['command']}`", "",
          f"- model: {meta['model']}; {meta['steps']} decoder steps (1 s at 15 FPS), batch 1, one intra-op thread.",
          f"- machine: {meta['cpu']} ({meta['cores']} cores, this process on CPU {meta['affinity']}); torch "
          f"{meta['torch']}, onnxruntime {meta['onnxruntime']}; {meta['calls']} calls after {meta['warmup']} "
          "warm-up rounds per pair.",
          "- each row is timed beside `before` in the same process, calls interleaved (before, row, before, row ...): "
          "`before_p50_ms` is that pair's `before`, `ratio` = p50 / before p50 (the ratio carries, the machine's "
          "speed moves). The rows down to `row` add an idea each, `encoder` and `loop` try one on the network now; "
          "`predict` times `Predictor.predict` (input checks included) of `before` and of the network now, the "
          "others the bare `InferenceSession.run`.",
          "- `onnx_nodes` / `onnx_nodes_ort`: nodes one call runs, exported / after ORT's graph optimisations (a Loop "
          "counts its body once per trip). `max_abs_vs_committed_m`: largest |ORT - the committed PyTorch forward| "
          "over batch 1 and 3, input lengths t_in and t_in + 7.", "",
          show.to_markdown(index=False), "",
          f"Before -> now through `Predictor.predict`: {last['before_p50_ms']:.3f} ms -> {last['p50_ms']:.3f} ms p50 "
          f"(ratio {last['ratio']:.3f}).", ""]
    atomic_write_text(out / "onnx_speed.md", "\n".join(md))


def environment(command: str, model: str, steps: int, calls: int, warmup: int) -> dict:
    """The machine, the library versions and the settings of a run."""
    import onnxruntime  # versions only

    affinity = sorted(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else []
    return {"command": command, "model": model, "steps": steps, "cpu": cpu_model(), "cores": os.cpu_count(),
            "affinity": ",".join(map(str, affinity)) or "any", "torch": torch.__version__,
            "onnxruntime": onnxruntime.__version__, "calls": calls, "warmup": warmup}


def _parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="hriml-bench onnx-speed",
                                 description="the chosen forecaster on ONNX Runtime: one graph per idea of issue 16, "
                                             "each timed beside the committed network")
    ap.add_argument("--checkpoint", type=Path, default=None,
                    help="a point-forecast Seq2Seq checkpoint (default: fresh weights of seq2seq_t2v64, 1 s horizon)")
    ap.add_argument("--calls", type=int, default=2000, help="timed calls per graph and pair (after warm-up)")
    ap.add_argument("--warmup", type=int, default=200)
    ap.add_argument("--out", type=Path, default=Path("experiments/runtime"))
    return ap


def main(argv: list[str] | None = None) -> int:
    """``hriml-bench onnx-speed``: build, check and time every idea's graph, write ``onnx_speed.{csv,md}``."""
    argv = list(sys.argv[2:] if argv is None else argv)
    ap = _parser()
    args = ap.parse_args(argv)
    if args.calls < 1 or args.warmup < 0:
        ap.error("--calls must be >= 1 and --warmup >= 0")
    if args.checkpoint is not None and not args.checkpoint.is_file():
        print(f"hriml-bench: error: --checkpoint {args.checkpoint} is not a file", file=sys.stderr)
        return 2
    affinity = sorted(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else []
    pin = f"taskset -c {affinity[0]} " if len(affinity) == 1 else ""
    command = f"{pin}hriml-bench onnx-speed" + "".join(" " + shlex.quote(a) for a in argv)
    try:
        df = bench_onnx_speed(args.checkpoint, args.calls, args.warmup, progress=lambda s: print(s, flush=True))
    except (FileNotFoundError, ValueError) as e:
        print(f"hriml-bench: error: {e}", file=sys.stderr)
        return 2
    model = (str(args.checkpoint) if args.checkpoint is not None else
             "seq2seq_t2v64, fresh weights of its config (the head's output layer at random, std 0.02)")
    meta = environment(command, model, int(df["steps"].iloc[0]), args.calls, args.warmup)
    write_tables(df, args.out, meta)
    print((args.out / "onnx_speed.md").read_text())
    return 0
