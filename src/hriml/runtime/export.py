"""ONNX export of a trained forecaster, refused unless ONNX Runtime matches PyTorch.

:func:`export_onnx` writes, for a checkpoint of ``hriml-train``:

``<stem>.onnx``               the whole :class:`~hriml.models.pose_forecaster.PoseForecaster` as one graph:
                              body-frame normalisation, the network (Seq2Seq: decoder loop unrolled over
                              ``t_out``; siMLPe: fixed DCT matmuls and MLP blocks, the last ``t_in`` frames
                              of a longer input) and de-normalisation. Input ``past`` float32 (B, T, J, 3) metres,
                              output ``future`` (B, t_out, J, 3); batch and time axes dynamic. For a mixture
                              (``gmm``) model this is its point forecast (the mixture mean fed back).
``<stem>.encoder.onnx``       mixture models only, for beam search outside the graph:
                              ``past -> y0, enc_states, s0, origin, rot[, keys]`` (body frame, scaled;
                              ``keys`` = W_h h_i of Eq. 7, projected once per sequence).
``<stem>.decoder_step.onnx``  ``y_prev, s_prev, enc_states[, keys] -> logits, means, log_scales, s``: one step
                              of Eq. 10 with the mixture head. :class:`~hriml.runtime.predictor.OnnxPredictor`
                              runs the beam loop over the two in NumPy.

Every file is a self-contained ONNX model with the same ``hriml.*`` metadata (``metadata_props``), its
``hriml.role`` and an ``hriml.export_id`` that ties the three together; the forecaster names its sidecars in
``hriml.beam.encoder`` / ``hriml.beam.decoder_step``. Keys: ``format_version``, ``kind``, ``role``, ``name``,
``layout``, ``joints`` (JSON), ``fps``, ``t_in``, ``t_out``, ``canonicalize``, ``scale`` (JSON, the body-frame
normalisation), ``output``, ``config`` (the network config, JSON), ``hparams`` (JSON), ``n_params``,
``torch_version``, ``onnx_version``, ``onnxruntime_version``, ``opset``, ``tolerance``, ``parity_max_abs_m``,
``parity`` (JSON), ``source_checkpoint``, ``exported_at``.

Exporter: the TorchScript one (``dynamo=False``); onnxscript before 0.7.1 silently miscomputes GRU.
Parity: before anything appears at ``out``, ORT runs against PyTorch (eval mode) on realistic poses —
windows of a seeded synthetic work session, each turned and moved at random — at batch sizes and input
lengths other than the export example (B=2, T=t_in); beam models also run the NumPy beam loop against
:meth:`Seq2SeqForecaster.beam_search`. Beyond ``tolerance`` (max abs difference, metres) :class:`ParityError`
names the worst difference and where it is, and no file is written. Files go through temporary files in the
target folder and ``os.replace`` (:func:`hriml.files.atomic_path`: the usual ``0666 & ~umask`` permissions, so
other users can read them): sidecars first, the forecaster file last, so its presence means a complete,
checked export; a failed export leaves what was there before untouched.

:func:`log_export_to_mlflow` logs an export's files to its checkpoint's MLflow run; ``hriml-export`` uses it
for the 3D pose CNN and action classifier exports too.
"""

from __future__ import annotations

import io
import json
import logging
import os
import tempfile
import time
import uuid
import warnings
from contextlib import ExitStack
from dataclasses import dataclass, field
from datetime import datetime, timezone
from functools import lru_cache
from pathlib import Path

import numpy as np
import torch
from torch import nn

from hriml.data.synthetic import generate_sequence, make_subjects
from hriml.files import atomic_path
from hriml.models.seq2seq import count_parameters
from hriml.runtime.predictor import (
    FORMAT_VERSION,
    META_PREFIX,
    beam_search_numpy,
    from_body_numpy,
    make_session_options,
)
from hriml.skeleton import convert_layout, get_layout

__all__ = ["export_onnx", "ExportReport", "ParityError", "parity_poses", "default_export_path",
           "log_export_to_mlflow"]

log = logging.getLogger("hriml.export")

EXAMPLE_BATCH = 2  # the export example's batch size; parity runs at others


class ParityError(ValueError):
    """ONNX Runtime's output differs from PyTorch's by more than the tolerance; nothing was written."""

    def __init__(self, message: str, worst: float, where: dict):
        super().__init__(message)
        self.worst, self.where = worst, where


@dataclass
class ExportReport:
    """What :func:`export_onnx` wrote and measured."""

    checkpoint: Path
    path: Path  # the forecaster file (<stem>.onnx)
    files: dict[str, Path]  # role -> file: forecaster[, encoder, decoder_step]
    model: str
    output: str
    opset: int
    tolerance: float
    parity: dict[tuple[int, int], float]  # (B, T) -> max abs difference (m), forecaster graph
    beam_parity: dict[tuple[int, int], float] = field(default_factory=dict)  # (B, T) -> m, NumPy beam loop
    beam_width: int = 1
    nodes: dict[str, int] = field(default_factory=dict)  # role -> len(model.graph.node)
    nodes_ort: dict[str, int] = field(default_factory=dict)  # role -> nodes after ORT's graph optimisation
    seconds: float = 0.0
    mlflow_run_id: str | None = None
    mlflow_model: dict | None = None  # model_uri, registered_name, version, alias (log_onnx_model)

    @property
    def max_error(self) -> float:
        return max([*self.parity.values(), *self.beam_parity.values()], default=0.0)

    def to_dict(self) -> dict:
        return {
            "checkpoint": str(self.checkpoint), "path": str(self.path),
            "files": {k: str(v) for k, v in self.files.items()}, "model": self.model, "output": self.output,
            "opset": self.opset, "tolerance": self.tolerance, "max_error_m": self.max_error,
            "parity_m": {f"B{b}_T{t}": v for (b, t), v in self.parity.items()},
            "beam_parity_m": {f"B{b}_T{t}": v for (b, t), v in self.beam_parity.items()},
            "beam_width": self.beam_width, "nodes": self.nodes, "nodes_ort": self.nodes_ort,
            "seconds": self.seconds, "mlflow_run_id": self.mlflow_run_id,
        }

    def table(self) -> str:
        """A short plain-text report: files with node counts, then parity per (batch, length)."""
        lines = [f"exported {self.model} ({self.output} output, opset {self.opset}) in {self.seconds:.1f} s "
                 f"from {self.checkpoint}"]
        w = max(len(r) for r in self.files)
        lines.append(f"  {'graph':<{w}}  {'nodes':>6}  {'ort':>6}  file")
        for role, p in self.files.items():
            lines.append(f"  {role:<{w}}  {self.nodes.get(role, 0):>6}  {self.nodes_ort.get(role, 0):>6}  {p}")
        lines.append(f"  parity, max |ORT - PyTorch| in m (tolerance {self.tolerance:g}):")
        lines.append(f"  {'batch':>5}  {'T':>4}  {'forecast':>9}" + (f"  {'beam ' + str(self.beam_width):>9}"
                                                                      if self.beam_parity else ""))
        for (b, t), e in self.parity.items():
            row = f"  {b:>5}  {t:>4}  {e:>9.2e}"
            if self.beam_parity:
                row += f"  {self.beam_parity.get((b, t), float('nan')):>9.2e}"
            lines.append(row)
        if self.mlflow_run_id:
            lines.append(f"  logged to MLflow run {self.mlflow_run_id}")
        return "\n".join(lines)


# --------------------------------------------------------------------------------------------------------
# graphs

class _BeamEncoder(nn.Module):
    """``past (B, T, J, 3) -> y0, enc_states, s0, origin, rot[, keys]``: body frame + the network's encoder."""

    def __init__(self, forecaster):
        super().__init__()
        self.fc = forecaster

    def forward(self, past):
        b, t, j, _ = past.shape
        x, origin, rot = self.fc.to_body(past)
        x = x.reshape(b, t, j * 3)
        enc_states, keys, s0 = self.fc.net.encode(x)
        out = (x[:, -1], enc_states, s0, origin, rot)
        return out if keys is None else (*out, keys)


class _BeamDecoderStep(nn.Module):
    """One decoder step, Eq. 10, with the mixture head: ``-> logits, means, log_scales, s``."""

    def __init__(self, net):
        super().__init__()
        self.net = net

    def forward(self, y_prev, s_prev, enc_states, keys=None):
        (logits, means, log_scales), s = self.net.decode_step(y_prev, s_prev, enc_states, keys)
        return logits, means, log_scales, s


def _export_bytes(module: nn.Module, args: tuple, input_names, output_names, dynamic_axes, opset: int) -> bytes:
    module.eval()  # torch.onnx.export restores the previous mode afterwards; the wrappers stay in eval
    buf = io.BytesIO()
    with warnings.catch_warnings():
        # TorchScript exporter chatter: its own deprecation, torch's GRU input checks while tracing, and a GRU
        # batch-size note; the parity check below is what guards the result
        warnings.filterwarnings("ignore", category=torch.jit.TracerWarning)
        warnings.filterwarnings("ignore", message=".*legacy TorchScript-based ONNX export.*")
        warnings.filterwarnings("ignore", message=".*batch_size other than 1.*")
        warnings.filterwarnings("ignore", category=DeprecationWarning)
        with torch.no_grad():
            torch.onnx.export(module, args, buf, dynamo=False, input_names=list(input_names),
                              output_names=list(output_names), dynamic_axes=dynamic_axes, opset_version=opset,
                              do_constant_folding=True)
    return buf.getvalue()


def _declare_shape(model, output: str, dims: list) -> None:
    (value,) = [v for v in model.graph.output if v.name == output]
    shape = value.type.tensor_type.shape
    del shape.dim[:]
    for d in dims:
        if isinstance(d, str):
            shape.dim.add().dim_param = d
        else:
            shape.dim.add().dim_value = int(d)


def _session(model_bytes: bytes, optimized_path: Path | None = None):
    import onnxruntime as ort  # heavy optional dependency: only parity and node counting run a session here

    so = make_session_options(1)  # small graphs: one thread is fastest and immune to a busy machine
    if optimized_path is not None:
        so.optimized_model_filepath = str(optimized_path)
        so.log_severity_level = 3  # not the "hardware-specific optimisations" note: the file is only counted
    return ort.InferenceSession(model_bytes, sess_options=so, providers=["CPUExecutionProvider"])


def ort_optimized(model_bytes: bytes):
    """The ``onnx.ModelProto`` ONNX Runtime runs after its graph optimisations (one thread, CPU), whose node count
    bounds a small model at batch 1."""
    import onnx  # heavy optional dependency: the runtime reads ONNX files without it

    with tempfile.TemporaryDirectory() as d:
        p = Path(d) / "optimized.onnx"
        _session(model_bytes, p)
        return onnx.load(str(p))


def _ort_nodes(model_bytes: bytes) -> int:
    """Node count of the graph ORT runs (after its optimisations), the per-operator overhead that matters."""
    return len(ort_optimized(model_bytes).graph.node)


# hooks the tests patch to corrupt ORT's output
def _run_forecast(session, x: np.ndarray) -> np.ndarray:
    return session.run(["future"], {"past": x})[0]


def _run_encoder(session, x: np.ndarray) -> dict[str, np.ndarray]:
    names = [o.name for o in session.get_outputs()]
    return dict(zip(names, session.run(names, {"past": x})))


def _make_step(session):
    ins = [i.name for i in session.get_inputs()]
    outs = [o.name for o in session.get_outputs()]

    def step(y_prev, s_prev, enc_states, keys):
        feeds = {"y_prev": y_prev, "s_prev": s_prev, "enc_states": enc_states, "keys": keys}
        d = dict(zip(outs, session.run(outs, {k: feeds[k] for k in ins})))
        return d["logits"], d["means"], d["log_scales"], d["s"]

    return step


# --------------------------------------------------------------------------------------------------------
# parity inputs: plausible people

@lru_cache(maxsize=8)
def _session_poses(layout: str, fps: float, n_frames: int, seed: int) -> np.ndarray:
    subject = make_subjects(1, seed=seed)[0]
    seq = generate_sequence(subject, np.random.default_rng(seed), duration_s=max(n_frames / fps, 1.0) + 1.0,
                            fps=fps)
    return convert_layout(seq.poses, "INHARD17", layout).astype(np.float32)


def parity_poses(layout: str, fps: float, batch: int, length: int, seed: int = 0) -> np.ndarray:
    """``(batch, length, J, 3)`` float32 windows of a seeded synthetic work session (metres, z up), each
    turned about z and moved by up to 2 m at random, plus 5 mm of noise: poses a robot would see."""
    rng = np.random.default_rng(seed + 1000 * batch + length)
    seq = _session_poses(layout, float(fps), max(4 * length, 300), seed)
    starts = rng.integers(0, len(seq) - length + 1, size=batch)
    x = np.stack([seq[s:s + length] for s in starts]).astype(np.float64)
    yaw = rng.uniform(-np.pi, np.pi, batch)
    c, s = np.cos(yaw), np.sin(yaw)
    R = np.zeros((batch, 3, 3))
    R[:, 0, 0], R[:, 0, 1], R[:, 1, 0], R[:, 1, 1], R[:, 2, 2] = c, -s, s, c, 1.0
    shift = np.concatenate([rng.uniform(-2, 2, (batch, 2)), np.zeros((batch, 1))], axis=1)
    x = np.einsum("btjk,bik->btji", x, R) + shift[:, None, None, :]
    x += rng.normal(0.0, 0.005, x.shape)
    return x.astype(np.float32)


# --------------------------------------------------------------------------------------------------------

def default_export_path(ckpt: str | Path, model_name: str) -> Path:
    """``<run>/export/<model>.onnx`` for a checkpoint at ``<run>/checkpoints/<file>.ckpt``."""
    ckpt = Path(ckpt)
    run = ckpt.parent.parent if ckpt.parent.name == "checkpoints" else ckpt.parent
    return run / "export" / f"{model_name or ckpt.stem}.onnx"


def _sidecar(path: Path, role: str) -> Path:
    return path.with_name(f"{path.stem}.{role}.onnx")


def _worst(diff: np.ndarray, layout: str) -> dict:
    idx = np.unravel_index(int(np.argmax(diff)), diff.shape)
    where = {"sample": int(idx[0])}
    if diff.ndim == 4:  # (B, t_out, J, 3)
        where.update(future_frame=int(idx[1]) + 1, joint=get_layout(layout).joints[idx[2]], axis="xyz"[idx[3]])
    elif diff.ndim == 5:  # beams (B, K, t_out, J, 3)
        where.update(beam=int(idx[1]), future_frame=int(idx[2]) + 1, joint=get_layout(layout).joints[idx[3]],
                     axis="xyz"[idx[4]])
    return where


def _finite_or_raise(a: np.ndarray, what: str) -> None:
    if not np.isfinite(a).all():
        raise ParityError(f"parity check failed: {what} contains NaN/inf; no file written", float("inf"),
                          {"graph": what})


def _write_together(files: dict[str, Path], data: dict[str, bytes]) -> None:
    """Write each role's bytes to its file atomically (:func:`hriml.files.atomic_path`): all temporary files
    first, then the sidecars moved into place and the forecaster last, so its presence means a complete export;
    on any error no temporary file is left and files not yet replaced keep what they held."""
    with ExitStack() as stack:  # unwinds last-in first-out: the forecaster, entered first, is replaced last
        order = ["forecaster", *(r for r in data if r != "forecaster")]
        temps = {role: stack.enter_context(atomic_path(files[role])) for role in order}
        for role in order:
            temps[role].write_bytes(data[role])


def export_onnx(ckpt: str | Path, out: str | Path | None = None, opset: int = 17, tolerance: float = 1e-4,
                batch_sizes=(1, 3, 16), lengths=None, log_to_mlflow: bool = True, register: str | None = None,
                alias: str | None = "candidate") -> ExportReport:
    """Export the checkpoint ``ckpt`` to ONNX at ``out`` (default ``<run>/export/<model>.onnx``).

    Parity: ORT vs PyTorch at every ``(B, T)`` of ``batch_sizes`` x ``lengths`` (default ``(t_in, t_in + 7)``);
    beyond ``tolerance`` metres (max abs difference) raises :class:`ParityError` and writes nothing. With
    ``log_to_mlflow`` and ``<run>/metrics.json`` naming an ``mlflow_run_id``, the files are logged as that
    run's artifacts under ``onnx/`` (best effort: a warning if the store cannot be reached), and the forecaster
    as that run's MLflow model ``forecaster`` (signature and input example;
    :func:`hriml.runtime.mlflow_models.log_onnx_model`). ``register``: also a new version of the registered model
    of that name, with ``alias`` pointed at it (a checkpoint without a run gets one in experiment
    ``hriml-export``); ``load_predictor("models:/<register>@<alias>")`` opens it.
    """
    t0 = time.perf_counter()
    threads = torch.get_num_threads()
    torch.set_num_threads(1)  # small recurrent models: one thread is fastest, and spared oversubscription
    try:
        report = _export(ckpt, out, opset, tolerance, batch_sizes, lengths, log_to_mlflow, t0)
    finally:
        torch.set_num_threads(threads)
    if log_to_mlflow or register:
        report.mlflow_model = _log_model(report, register, alias)
    return report


def _export(ckpt, out, opset, tolerance, batch_sizes, lengths, log_to_mlflow, t0) -> ExportReport:
    """:func:`export_onnx` at one torch thread: check, build the graphs, run parity, stamp, write, report."""
    ckpt = Path(str(ckpt)).expanduser()
    batch_sizes = _check_settings(tolerance, opset, batch_sizes)
    src = _load(ckpt)
    lengths = _check_lengths(lengths, src.fc.t_in)
    out = _out_path(out, ckpt, src.name)
    graphs = _graphs(src, opset)
    models = _checked_models(graphs, src)
    parity, beam_parity = _parity(src, graphs, lengths, batch_sizes, tolerance, out)
    files = _files(out, src.gmm)
    _stamp(models, _metadata(src, ckpt, files, opset, tolerance, parity, beam_parity), src, ckpt)
    nodes = {role: len(m.graph.node) for role, m in models.items()}
    nodes_ort = {role: _ort_nodes(b) for role, b in graphs.items()}
    _write(files, models, out)
    report = ExportReport(checkpoint=ckpt, path=out, files=files, model=src.name, output=src.output, opset=opset,
                          tolerance=float(tolerance), parity=parity, beam_parity=beam_parity,
                          beam_width=src.beam_width, nodes=nodes, nodes_ort=nodes_ort)
    report.seconds = time.perf_counter() - t0
    if log_to_mlflow:
        report.mlflow_run_id = _log_to_mlflow(ckpt, report)
    return report


@dataclass
class _Source:
    """The checkpoint's forecaster (eval mode) and what the export reads of it."""

    fc: nn.Module  # PoseForecaster
    hp: dict  # the checkpoint's hyper-parameters
    name: str
    fps: float
    gmm: bool  # a mixture model: beam sidecars
    beam_width: int

    @property
    def output(self) -> str:
        return "gmm" if self.gmm else "point"


def _check_settings(tolerance, opset, batch_sizes) -> tuple[int, ...]:
    """Refuse a bad tolerance, opset or batch sizes before any work; the batch sizes as integers."""
    if not (isinstance(tolerance, (int, float)) and tolerance >= 0 and np.isfinite(tolerance)):
        raise ValueError(f"tolerance must be a finite number >= 0 (metres), got {tolerance!r}")
    if int(opset) != opset or not 14 <= opset <= 20:
        raise ValueError(f"opset must be an integer in 14..20, got {opset!r}")
    batch_sizes = tuple(int(b) for b in batch_sizes)
    if not batch_sizes or min(batch_sizes) < 1:
        raise ValueError(f"batch_sizes must be positive integers, got {batch_sizes!r}")
    return batch_sizes


def _check_lengths(lengths, t_in: int) -> tuple[int, ...]:
    """The parity input lengths (default ``(t_in, t_in + 7)``), refused unless positive integers."""
    lengths = (t_in, t_in + 7) if lengths is None else tuple(int(t) for t in lengths)
    if not lengths or min(lengths) < 1:
        raise ValueError(f"lengths must be positive integers, got {lengths!r}")
    return lengths


def _load(ckpt: Path) -> _Source:
    """The forecaster of the checkpoint ``ckpt`` (:func:`hriml.training.checkpoint.load_forecast_module`)."""
    from hriml.training.checkpoint import load_forecast_module  # brings lightning (seconds): forecaster exports only

    module = load_forecast_module(ckpt)
    hp = dict(module.hparams)
    fc = module.forecaster.eval()
    gmm = getattr(fc.net, "output", "point") == "gmm"
    beam_width = int(getattr(fc.net, "beam_width", 1) or 1) if gmm else 1
    return _Source(fc, hp, str(hp.get("name") or ckpt.stem), float(hp["fps"]), gmm, beam_width)


def _out_path(out, ckpt: Path, name: str) -> Path:
    """The forecaster file: ``out`` (a folder gets ``<name>.onnx``) or :func:`default_export_path`, absolute."""
    out = default_export_path(ckpt, name) if out is None else Path(str(out)).expanduser()
    if out.is_dir():
        out = out / f"{name}.onnx"
    if out.suffix != ".onnx":
        raise ValueError(f"out={out}: the export file must end in .onnx")
    return out.resolve()


def _graphs(src: _Source, opset: int) -> dict[str, bytes]:
    """The exported graphs by role: the forecaster, and for a mixture model the beam encoder and decoder step."""
    fc = src.fc
    example = _example(fc, src.fps)
    graphs: dict[str, bytes] = {"forecaster": forecaster_graph(fc, src.fps, opset)}
    if src.gmm:
        graphs.update(_beam_graphs(fc, example, opset))
    return graphs


def _example(fc, fps: float) -> torch.Tensor:
    """The export example: ``EXAMPLE_BATCH`` windows of ``t_in`` frames (parity runs at other sizes)."""
    return torch.from_numpy(parity_poses(fc.layout, fps, EXAMPLE_BATCH, fc.t_in, seed=99))


def forecaster_graph(fc: nn.Module, fps: float, opset: int = 17) -> bytes:
    """The forecaster graph of :func:`export_onnx` (``past (batch, time, J, 3) -> future (batch, t_out, J, 3)``)
    of a :class:`~hriml.models.pose_forecaster.PoseForecaster`, as bytes, without parity, checks or metadata;
    ``hriml-bench onnx-speed`` exports its variants of the network with it."""
    return _export_bytes(fc, (_example(fc, fps),), ["past"], ["future"],
                         {"past": {0: "batch", 1: "time"}, "future": {0: "batch"}}, opset)


def export_graph(module: nn.Module, args: tuple, input_names, output_names, dynamic_axes, opset: int = 17) -> bytes:
    """Any module traced to ONNX bytes the way every hriml graph is (TorchScript exporter, eval mode, the tracer's
    chatter silenced, constants folded)."""
    return _export_bytes(module, args, input_names, output_names, dynamic_axes, opset)


def _beam_graphs(fc, example, opset: int) -> dict[str, bytes]:
    """The beam sidecars of a mixture forecaster: ``encoder`` and ``decoder_step`` (module docstring)."""
    net = fc.net
    enc_mod = _BeamEncoder(fc)
    enc_out = ["y0", "enc_states", "s0", "origin", "rot"] + (["keys"] if net.attention is not None else [])
    rows = {0: "batch"}
    enc_axes = {"past": {0: "batch", 1: "time"}, "y0": rows, "enc_states": {0: "batch", 1: "time"},
                "s0": {1: "batch"}, "origin": rows, "rot": rows, "keys": {0: "batch", 1: "time"}}
    graphs = {"encoder": _export_bytes(enc_mod, (example,), ["past"], enc_out,
                                       {k: v for k, v in enc_axes.items() if k in ["past", *enc_out]}, opset)}
    with torch.no_grad():
        y0, enc_states, s0, *_rest = enc_mod(example)
    keys = _rest[2] if len(_rest) == 3 else None
    dec_in = ["y_prev", "s_prev", "enc_states"] + (["keys"] if keys is not None else [])
    dec_args = (y0, s0, enc_states) + ((keys,) if keys is not None else ())
    dec_axes = {"y_prev": {0: "rows"}, "s_prev": {1: "rows"}, "enc_states": {0: "rows", 1: "time"},
                "keys": {0: "rows", 1: "time"}, "logits": {0: "rows"}, "means": {0: "rows"},
                "log_scales": {0: "rows"}, "s": {1: "rows"}}
    graphs["decoder_step"] = _export_bytes(_BeamDecoderStep(net), dec_args, dec_in,
                                           ["logits", "means", "log_scales", "s"],
                                           {k: v for k, v in dec_axes.items() if k in dec_in or k in
                                            ("logits", "means", "log_scales", "s")}, opset)
    return graphs


def _checked_models(graphs: dict[str, bytes], src: _Source) -> dict:
    """The graphs as ONNX models, the forecaster's output shape declared (its bytes in ``graphs`` updated), every
    model through the ONNX checker."""
    import onnx  # heavy optional dependency: the runtime reads ONNX files without it

    models = {role: onnx.load_from_string(b) for role, b in graphs.items()}
    # the tracer cannot see through PoseForecaster's reshape(b, -1, j, 3): declare future (batch, t_out, J, 3)
    _declare_shape(models["forecaster"], "future", ["batch", src.fc.t_out, src.fc.n_joints, 3])
    graphs["forecaster"] = models["forecaster"].SerializeToString()
    for m in models.values():
        onnx.checker.check_model(m)
    return models


def _parity(src: _Source, graphs: dict[str, bytes], lengths, batch_sizes, tolerance: float,
            out: Path) -> tuple[dict[tuple[int, int], float], dict[tuple[int, int], float]]:
    """ORT against PyTorch at every ``(B, T)``: ``(forecaster, beam)`` max abs differences (m); beyond
    ``tolerance`` a :class:`ParityError` naming the worst one."""
    sessions = {role: _session(b) for role, b in graphs.items()}
    parity: dict[tuple[int, int], float] = {}
    beam_parity: dict[tuple[int, int], float] = {}
    worst = (-1.0, {})
    for T in lengths:
        for B in batch_sizes:
            x = parity_poses(src.fc.layout, src.fps, B, T, seed=T)
            diff = _forecast_diff(src, sessions["forecaster"], x, B, T)
            parity[(B, T)] = float(diff.max())
            if parity[(B, T)] > worst[0]:
                worst = (parity[(B, T)], {"graph": "forecaster", "batch": B, "T": T, **_worst(diff, src.fc.layout)})
            if src.gmm:
                diff = _beam_diff(src, sessions, x, B, T)
                beam_parity[(B, T)] = float(diff.max())
                if beam_parity[(B, T)] > worst[0]:
                    worst = (beam_parity[(B, T)], {"graph": f"encoder + decoder_step, beam {src.beam_width}",
                                                   "batch": B, "T": T, **_worst(diff, src.fc.layout)})
    if worst[0] > tolerance:
        where = ", ".join(f"{k} {v}" for k, v in worst[1].items())
        raise ParityError(f"parity check failed: ONNX Runtime differs from PyTorch by {worst[0]:.3g} m > "
                          f"tolerance {tolerance:g} m (worst at {where}); no file written to {out}",
                          worst[0], worst[1])
    return parity, beam_parity


def _forecast_diff(src: _Source, session, x: np.ndarray, B: int, T: int) -> np.ndarray:
    """``|ORT - PyTorch|`` of the forecaster graph on ``x`` (refused when ORT's output is not finite or is shaped
    otherwise)."""
    with torch.no_grad():
        ref = src.fc(torch.from_numpy(x)).numpy()
    got = _run_forecast(session, x)
    _finite_or_raise(got, f"ONNX Runtime forecast at batch {B}, T {T}")
    if got.shape != ref.shape:
        raise ParityError(f"parity check failed: ORT output shape {got.shape} != PyTorch {ref.shape} at "
                          f"batch {B}, T {T}; no file written", float("inf"), {"batch": B, "T": T})
    return np.abs(got.astype(np.float64) - ref)


def _beam_diff(src: _Source, sessions: dict, x: np.ndarray, B: int, T: int) -> np.ndarray:
    """``|NumPy beam loop over the sidecars - Seq2SeqForecaster.beam_search|`` on ``x`` (top beam)."""
    fc = src.fc
    with torch.no_grad():
        ref_t, _ = fc.beam_search(torch.from_numpy(x), beam_width=src.beam_width, top_k=1)
    enc = _run_encoder(sessions["encoder"], x)
    traj, _ = beam_search_numpy(enc, _make_step(sessions["decoder_step"]), src.beam_width, 1,
                                int(fc.net.n_mixtures), fc.t_out)
    got_b = from_body_numpy(traj.reshape(B, 1, fc.t_out, fc.n_joints, 3), enc["origin"], enc["rot"],
                            fc.scale.numpy())
    _finite_or_raise(got_b, f"ONNX Runtime beam search at batch {B}, T {T}")
    return np.abs(got_b.astype(np.float64) - ref_t.numpy())


def _files(out: Path, gmm: bool) -> dict[str, Path]:
    """Role -> file: the forecaster at ``out``, a mixture model's sidecars beside it."""
    files = {"forecaster": out}
    if gmm:
        files["encoder"], files["decoder_step"] = _sidecar(out, "encoder"), _sidecar(out, "decoder_step")
    return files


def _metadata(src: _Source, ckpt: Path, files: dict[str, Path], opset: int, tolerance: float, parity: dict,
              beam_parity: dict) -> dict:
    """The ``hriml.*`` metadata every file of the export carries (module docstring), without ``role``."""
    import onnx  # heavy optional dependency: the runtime reads ONNX files without it
    import onnxruntime as ort  # heavy optional dependency: only its version is read here

    fc, hp = src.fc, src.hp
    meta = {
        "format_version": FORMAT_VERSION, "kind": hp.get("kind"), "name": src.name, "layout": fc.layout,
        "joints": json.dumps(list(get_layout(fc.layout).joints)), "fps": repr(src.fps), "t_in": fc.t_in,
        "t_out": fc.t_out, "canonicalize": fc.canonicalize, "scale": json.dumps([float(s) for s in fc.scale]),
        "output": src.output, "config": json.dumps(dict(hp.get("net") or {}), default=str),
        "hparams": json.dumps(hp, default=str), "n_params": count_parameters(fc.net),
        "beam_width": src.beam_width, "torch_version": torch.__version__, "onnx_version": onnx.__version__,
        "onnxruntime_version": ort.__version__, "opset": opset, "tolerance": repr(float(tolerance)),
        "parity_max_abs_m": repr(max([*parity.values(), *beam_parity.values()])),
        "parity": json.dumps({"forecaster": {f"B{b}_T{t}": v for (b, t), v in parity.items()},
                              **({"beam": {f"B{b}_T{t}": v for (b, t), v in beam_parity.items()}} if src.gmm
                                 else {})}),
        "source_checkpoint": str(ckpt.resolve()), "exported_at": datetime.now(timezone.utc).isoformat(),
        "export_id": uuid.uuid4().hex, "forecaster": files["forecaster"].name,
    }
    if src.gmm:
        meta["beam.encoder"], meta["beam.decoder_step"] = files["encoder"].name, files["decoder_step"].name
    return meta


def _stamp(models: dict, meta: dict, src: _Source, ckpt: Path) -> None:
    """Write ``meta`` (and each model's ``role``), the producer and a doc string into every model."""
    for role, m in models.items():
        del m.metadata_props[:]
        for k, v in {**meta, "role": role}.items():
            entry = m.metadata_props.add()
            entry.key, entry.value = META_PREFIX + k, str(v)
        m.producer_name, m.producer_version = "hriml", str(FORMAT_VERSION)
        m.doc_string = (f"hriml {src.name} {role} ({'mixture' if src.gmm else 'point'} output) exported from "
                        f"{ckpt.name}")


def _write(files: dict[str, Path], models: dict, out: Path) -> None:
    """Write every model to its file together (:func:`_write_together`); a clear error where ``out`` is not
    writable."""
    try:
        _write_together(files, {role: m.SerializeToString() for role, m in models.items()})
    except OSError as e:
        raise ValueError(f"out={out}: cannot write the export there ({type(e).__name__}: {e}); "
                         f"pass out=<writable path>.onnx") from None


# --------------------------------------------------------------------------------------------------------
# MLflow

def _run_id_of(ckpt: Path) -> str | None:
    run = ckpt.parent.parent if ckpt.parent.name == "checkpoints" else ckpt.parent
    metrics = run / "metrics.json"
    if not metrics.is_file():
        return None
    try:
        return json.loads(metrics.read_text()).get("mlflow_run_id") or None
    except (OSError, ValueError, AttributeError):
        log.warning("could not read %s; the export is not logged to MLflow", metrics)
        return None


def _log_to_mlflow(ckpt: Path, report: ExportReport) -> str | None:
    """Log the exported files to the checkpoint's MLflow run (``onnx/``); best effort, warns on failure."""
    return log_export_to_mlflow(ckpt, report.files.values(), {"export/parity_max_abs_m": report.max_error,
                                                              "export/nodes": float(report.nodes["forecaster"])})


def _log_model(report: ExportReport, register: str | None, alias: str | None) -> dict | None:
    """The forecaster as an MLflow model of the checkpoint's run (or of a new ``hriml-export`` run when
    registering a checkpoint that has none); ``None`` without a run to log into."""
    rid = report.mlflow_run_id  # the checkpoint's run, if the export's files could be logged to it
    if rid is None and not register:
        return None
    try:
        return _log_model_to(rid, report, register, alias)
    except Exception as e:  # an unreachable or locked store: the export itself stands  # noqa: BLE001
        msg = str(e).strip().splitlines()[0][:200] if str(e).strip() else type(e).__name__
        if register:  # asked for by name: the user must know it did not happen
            raise ValueError(f"export written to {report.path}, but not registered as {register!r}: "
                             f"{type(e).__name__}: {msg}") from None
        warnings.warn(f"export written, but its MLflow model not logged: {type(e).__name__}: {msg}",
                      RuntimeWarning, stacklevel=3)
        return None


def _log_model_to(rid: str | None, report: ExportReport, register: str | None, alias: str | None) -> dict:
    """:func:`_log_model`'s work: a new ``hriml-export`` run when there is none, then the model."""
    from mlflow.tracking import MlflowClient  # heavy optional dependency: only when an export is logged

    from hriml.runtime.mlflow_models import log_onnx_model  # pulls mlflow (see above)
    from hriml.training.tracking import ensure_experiment, resolve_tracking_uri, source_tags  # hydra: logging only

    uri, art = resolve_tracking_uri(None, Path.cwd())
    if rid is None:
        exp = ensure_experiment(uri, "hriml-export", art)
        tags = {**source_tags(), "hriml.checkpoint": str(report.checkpoint)}
        rid = MlflowClient(tracking_uri=uri).create_run(exp, run_name=f"export {report.model}", tags=tags).info.run_id
    meta = _onnx_meta(report.path)
    example = parity_poses(meta["layout"], float(meta["fps"]), 2, int(meta["t_in"]), seed=0)
    info = log_onnx_model(rid, report.path, example, uri, register, alias)
    log.info("MLflow model %s%s", info["model_uri"],
             f" registered as {register} version {info['version']} (alias {alias})" if register else "")
    return info


def _onnx_meta(path: Path) -> dict:
    """The ``hriml.*`` metadata of an exported file (without the prefix)."""
    import onnx  # heavy optional dependency: the runtime reads ONNX files without it

    model = onnx.load(str(path), load_external_data=False)
    return {p.key[len("hriml."):]: p.value for p in model.metadata_props if p.key.startswith("hriml.")}


def log_export_to_mlflow(ckpt: str | Path, files, metrics: dict[str, float]) -> str | None:
    """Log ``files`` as artifacts (``onnx/``) and ``metrics`` of an export to the MLflow run of the checkpoint
    ``ckpt`` (the ``mlflow_run_id`` of ``<run>/metrics.json``, ``<run>`` the checkpoint's run folder); return
    the run id, or ``None`` without one. Best effort: an unreachable store or a missing run warns."""
    rid = _run_id_of(Path(ckpt))
    if not rid:
        return None
    try:
        from mlflow.tracking import MlflowClient  # heavy optional dependency: only when an export is logged

        from hriml.training.tracking import resolve_tracking_uri, short_http_retries  # brings hydra: logging only

        with short_http_retries():
            uri = os.environ.get("MLFLOW_TRACKING_URI") or resolve_tracking_uri(None, Path.cwd())[0]
            client = MlflowClient(tracking_uri=uri)
            client.get_run(rid)
            for p in files:
                client.log_artifact(rid, str(p), "onnx")
            for k, v in metrics.items():
                client.log_metric(rid, k, float(v))
        return rid
    except Exception as e:  # unreachable server, missing run, locked store: the export itself stands  # noqa: BLE001
        msg = str(e).strip().splitlines()[0][:200] if str(e).strip() else type(e).__name__
        warnings.warn(f"export written, but not logged to MLflow run {rid}: {type(e).__name__}: {msg}",
                      RuntimeWarning, stacklevel=3)
        log.warning("export written, but not logged to MLflow run %s: %s", rid, msg)
        return None
