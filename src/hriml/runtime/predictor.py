"""One ``Predictor`` protocol for deployed forecasters, with PyTorch and ONNX Runtime backends.

Evaluation, replay and benchmarks use a forecaster only through :class:`Predictor`::

    from hriml.runtime import load_predictor
    p = load_predictor("outputs/train/<run>/checkpoints/best.ckpt")    # TorchPredictor
    p = load_predictor("outputs/train/<run>/export/seq2seq_t2v64.onnx", threads=1)  # OnnxPredictor
    future = p.predict(past)   # (T, J, 3) or (B, T, J, 3) metres -> (t_out, J, 3) / (B, t_out, J, 3)

Both backends check the input identically (:func:`check_window`): rank 3 or 4, three coordinates per joint,
the layout's joint count, at least ``t_in`` frames (the last ``t_in`` are used) with no NaN among them, and
optionally the frame rate of the caller's stream. Each problem is one ``ValueError`` naming what was expected.
Both check the output too (:func:`check_finite_output`, shared with the online predictor): a NaN or inf in a
forecast from finite input means the model diverged or its file is corrupt, and ``predict`` / ``predict_beams``
raise :class:`NonFiniteOutputError` naming the model instead of returning it.

ONNX files are those written by :func:`hriml.runtime.export.export_onnx`: a full forecaster graph
``past (B, T, J, 3) -> future (B, t_out, J, 3)`` with ``hriml.*`` metadata. A mixture (``gmm``) model also has
two sidecar graphs next to it, ``<stem>.encoder.onnx`` and ``<stem>.decoder_step.onnx``; with a beam width
above 1 :class:`OnnxPredictor` runs the beam loop of :meth:`Seq2SeqForecaster.beam_search` in NumPy over
them (:func:`beam_search_numpy`), vectorised over batch x beams. An ONNX file of another hriml model (the
action classifier, the 3D pose CNN, a QTC HMM classifier) is refused naming what it is and what loads it.

Benchmarks: ``OnnxPredictor(path, threads=1)`` pins ORT's intra-op pool to one thread (``threads=None``: ORT's
default, one per physical core); ``p.session`` is the raw ``onnxruntime.InferenceSession`` and
``p.raw(x)`` runs a prepared ``(B, T, J, 3)`` float32 array without the input checks (both backends).
"""

from __future__ import annotations

import json
import math
import zipfile
from collections.abc import Callable
from pathlib import Path
from types import SimpleNamespace
from typing import Any, Protocol, runtime_checkable

import numpy as np

from hriml import kinds
from hriml.checks import NonFiniteError
from hriml.onnx_sessions import open_session, session_options
from hriml.runtime.mlflow_models import download_model, is_model_uri
from hriml.skeleton import get_layout

__all__ = [
    "Predictor",
    "NonFiniteOutputError",
    "TorchPredictor",
    "OnnxPredictor",
    "load_predictor",
    "check_window",
    "check_finite_output",
    "beam_search_numpy",
    "from_body_numpy",
    "make_session_options",
    "read_metadata",
    "META_PREFIX",
    "FORMAT_VERSION",
    "REQUIRED_METADATA",
]

META_PREFIX = "hriml."
FORMAT_VERSION = 1
_LOG_2PI = math.log(2.0 * math.pi)
# keys (without the prefix) every hriml ONNX graph carries; a missing one is named in the error
REQUIRED_METADATA = ("format_version", "kind", "role", "name", "layout", "joints", "fps", "t_in", "t_out",
                     "canonicalize", "scale", "output", "config")


@runtime_checkable
class Predictor(Protocol):
    """What evaluation, replay and benchmarks use, identically for every backend."""

    backend: str  # "torch" or "onnxruntime"
    layout: str
    n_joints: int
    fps: float
    t_in: int
    t_out: int
    name: str

    def predict(self, past: np.ndarray, fps: float | None = None) -> np.ndarray:
        """``(T, J, 3)`` or ``(B, T, J, 3)`` metres -> ``(t_out, J, 3)`` / ``(B, t_out, J, 3)``; last t_in used."""
        ...


# --------------------------------------------------------------------------------------------------------
# input checks shared by both backends

def check_window(past: Any, layout: str, t_in: int, fps: float | None = None, model_fps: float | None = None,
                 what: str = "past poses") -> tuple[np.ndarray, bool]:
    """Validate ``past`` and return ``(x, single)``: ``x`` the last ``t_in`` frames ``(B, t_in, J, 3)`` float32.

    ``single`` says ``past`` was one window ``(T, J, 3)``. Only the frames used are checked for NaN/inf.
    ``fps`` (the caller's stream rate), when given, must equal ``model_fps``.
    """
    lay = get_layout(layout)
    J = lay.n_joints
    try:
        arr = np.asarray(past, dtype=np.float32)
    except (TypeError, ValueError) as e:
        raise ValueError(f"{what}: expected a numeric array (T, {J}, 3) or (B, T, {J}, 3) in metres, "
                         f"could not convert it ({e})") from None
    if arr.ndim not in (3, 4):
        raise ValueError(f"{what}: expected shape (T, {J}, 3) or (B, T, {J}, 3) for layout {lay.name}, "
                         f"got {tuple(arr.shape)}")
    if arr.shape[-1] != 3:
        raise ValueError(f"{what}: expected 3 coordinates (x, y, z in metres) per joint, got {arr.shape[-1]} "
                         f"(shape {tuple(arr.shape)})")
    if arr.shape[-2] != J:
        raise ValueError(f"{what}: expected {J} joints of layout {lay.name}, got {arr.shape[-2]} "
                         f"(shape {tuple(arr.shape)}; hriml.skeleton.convert_layout maps between layouts)")
    if fps is not None and model_fps is not None and not math.isclose(float(fps), float(model_fps), rel_tol=1e-3):
        raise ValueError(f"{what}: sequence at {float(fps):g} FPS, but the model expects {float(model_fps):g} FPS "
                         f"(resample first, e.g. hriml.data.sequence.resample)")
    single = arr.ndim == 3
    x = arr[None] if single else arr
    T = x.shape[1]
    if T < t_in:
        rate = f" ({t_in / model_fps:.2f} s at {model_fps:g} FPS)" if model_fps else ""
        raise ValueError(f"{what}: window of {T} frames is shorter than the model's input of {t_in} frames{rate}")
    x = np.ascontiguousarray(x[:, T - t_in:])
    finite = np.isfinite(x).all(axis=-1)  # (B, t_in, J)
    if not finite.all():
        b, t, j = np.argwhere(~finite)[0]
        where = f"window {b}, " if not single else ""
        raise ValueError(f"{what}: NaN/inf at {where}frame {T - t_in + t} (of the last {t_in} used), joint "
                         f"{lay.joints[j]!r}; the forecaster needs complete poses (fill gaps first)")
    return x, single


class NonFiniteOutputError(NonFiniteError):
    """A deployed model returned NaN/inf for a finite input: its weights diverged or its file is corrupt
    (a :class:`~hriml.checks.NonFiniteError`, so a ``ValueError``)."""


def check_finite_output(y: np.ndarray, what: str) -> np.ndarray:
    """Return ``y`` if all its values are finite, else raise :class:`NonFiniteOutputError` naming ``what`` (the
    model, e.g. ``"model 'seq2seq' (best.ckpt)"``), how many values are NaN/inf and where the first one is."""
    y = np.asarray(y)
    finite = np.isfinite(y)
    if not finite.all():
        first = tuple(int(i) for i in np.argwhere(~finite)[0])
        raise NonFiniteOutputError(
            f"{what} produced non-finite values ({int((~finite).sum())} of {y.size} NaN/inf, the first at index "
            f"{first} of an output shaped {tuple(y.shape)}) from a finite input: the model has diverged or its "
            f"file is corrupt; retrain it or re-export it from a good checkpoint")
    return y


def _check_beam(beam_width: int, top_k: int, n_mixtures: int, t_out: int) -> int:
    if int(beam_width) != beam_width or beam_width < 1:
        raise ValueError(f"beam_width must be an integer >= 1, got {beam_width!r}")
    n_final = min(int(beam_width), n_mixtures ** t_out)
    if int(top_k) != top_k or not 1 <= top_k <= n_final:
        raise ValueError(f"top_k must be in 1..min(beam_width, n_mixtures**t_out) = {n_final}, got {top_k!r}")
    return int(beam_width)


# --------------------------------------------------------------------------------------------------------
# the beam loop outside the graph

def _log_softmax(z: np.ndarray) -> np.ndarray:
    z = z - z.max(axis=-1, keepdims=True)
    return z - np.log(np.exp(z).sum(axis=-1, keepdims=True))


def beam_search_numpy(encoded: dict[str, np.ndarray], step: Callable[..., tuple], beam_width: int, top_k: int,
                      n_mixtures: int, t_out: int) -> tuple[np.ndarray, np.ndarray]:
    """:meth:`Seq2SeqForecaster.beam_search` in NumPy, over an exported encoder and decoder step.

    ``encoded``: the encoder graph's outputs ``y0`` (B, F), ``enc_states`` (B, T, E), ``s0`` (L, B, H) and,
    with attention, ``keys`` (B, T, A). ``step(y_prev, s_prev, enc_states, keys)`` returns
    ``(logits (N, M), means (N, M, F), log_scales (N, M, F), s (L, N, H))`` for N = B x live beams.
    Each beam expands into its M component means scored by the cumulative
    ``sum_t [log pi_m + log N(mu_m; mu_m, sigma_m)]``; the ``beam_width`` best are kept (ties: lower index
    first). Returns trajectories ``(B, top_k, t_out, F)`` in the scaled body frame and scores ``(B, top_k)``.
    """
    M = n_mixtures
    y, s = encoded["y0"], encoded["s0"]
    enc, keys = encoded["enc_states"], encoded.get("keys")
    B, Fd = y.shape
    K = beam_width
    score = np.zeros((B, 1), dtype=np.float32)
    offsets = np.arange(B)[:, None]
    repeated = {1: (enc, keys)}
    parents, choices = [], []
    n = 1
    for _ in range(t_out):
        if n not in repeated:
            repeated[n] = (np.repeat(enc, n, axis=0), None if keys is None else np.repeat(keys, n, axis=0))
        logits, means, log_scales, s = step(y, s, *repeated[n])
        # component score: log pi_m + log N(mu_m; mu_m, diag sigma_m^2)
        comp = _log_softmax(logits) - (log_scales.sum(-1) + np.float32(0.5 * _LOG_2PI * Fd))
        total = (score[:, :, None] + comp.reshape(B, n, M)).reshape(B, n * M)
        n_new = min(K, n * M)
        idx = np.argsort(-total, axis=1, kind="stable")[:, :n_new]  # best first
        score = np.take_along_axis(total, idx, axis=1)
        parent, m = idx // M, idx % M
        y = means.reshape(B, n, M, Fd)[offsets, parent, m]  # (B, n_new, F)
        s = np.ascontiguousarray(s[:, (offsets * n + parent).reshape(-1)])
        parents.append(parent)
        choices.append(y)
        y = y.reshape(B * n_new, Fd)
        n = n_new
    beam = np.broadcast_to(np.arange(top_k), (B, top_k))
    traj = []
    for t in reversed(range(t_out)):
        traj.append(np.take_along_axis(choices[t], beam[:, :, None], axis=1))
        beam = np.take_along_axis(parents[t], beam, axis=1)
    return np.stack(traj[::-1], axis=2), score[:, :top_k]


def from_body_numpy(y: np.ndarray, origin: np.ndarray, rot: np.ndarray, scale: np.ndarray) -> np.ndarray:
    """Undo :meth:`PoseForecaster.to_body`: y (B, K, t_out, J, 3) body frame -> world; origin (B, 3), rot (B, 3, 3)."""
    y = y * scale
    return np.einsum("bntji,bic->bntjc", y, rot) + origin[:, None, None, None, :]


# --------------------------------------------------------------------------------------------------------
# PyTorch backend

class _Common:
    backend: str
    layout: str
    n_joints: int
    fps: float
    t_in: int
    t_out: int
    name: str
    output: str
    n_mixtures: int
    beam_width: int
    config: dict
    source: str | None

    @property
    def _what(self) -> str:
        """The model as errors name it: its name and, when known, its file."""
        return f"model {self.name!r}" + (f" ({self.source})" if self.source else "")

    def _window(self, past, fps):
        return check_window(past, self.layout, self.t_in, fps=fps, model_fps=self.fps)

    def predict(self, past, fps: float | None = None) -> np.ndarray:
        """``(T, J, 3)`` or ``(B, T, J, 3)`` past poses (metres) -> ``(t_out, J, 3)`` / ``(B, t_out, J, 3)``.

        Uses the last ``t_in`` frames. ``fps``: the rate of the caller's sequence, checked against the model's.
        A mixture model with ``beam_width > 1`` returns the best beam's trajectory. A NaN/inf in the forecast
        raises :class:`NonFiniteOutputError` (the model diverged or its file is corrupt).
        """
        x, single = self._window(past, fps)
        if x.shape[0] == 0:
            y = np.zeros((0, self.t_out, self.n_joints, 3), np.float32)
        else:
            y = self._beams(x, self.beam_width, 1)[0][:, 0] if self._use_beam else self._forward(x)
        check_finite_output(y, self._what)
        return y[0] if single else y

    def predict_beams(self, past, top_k: int = 1, beam_width: int | None = None,
                      fps: float | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Mixture models: the ``top_k`` best beams ``(B, top_k, t_out, J, 3)`` and their log-likelihood
        scores ``(B, top_k)``, best first (without the batch axis for a single window).

        ``beam_width`` defaults to this predictor's (the model config's unless given to the loader). NaN/inf
        in the beams or scores raises :class:`NonFiniteOutputError`.
        """
        if self.output != "gmm":
            raise ValueError(f"predict_beams needs a mixture-output model (output: gmm); {self.name} has "
                             f"output {self.output!r}")
        width = _check_beam(self.beam_width if beam_width is None else beam_width, top_k, self.n_mixtures,
                            self.t_out)
        x, single = self._window(past, fps)
        traj, scores = self._beams(x, width, top_k)
        check_finite_output(traj, f"{self._what}, beam search,")
        check_finite_output(scores, f"{self._what}, beam scores,")
        return (traj[0], scores[0]) if single else (traj, scores)

    @property
    def _use_beam(self) -> bool:
        return self.output == "gmm" and self.beam_width > 1

    def _set_beam_width(self, beam_width: int | None) -> None:
        cfg_width = int(self.config.get("beam_width", 1) or 1) if self.output == "gmm" else 1
        if beam_width is None:
            self.beam_width = cfg_width
        elif self.output != "gmm":
            if int(beam_width) != 1:
                raise ValueError(f"beam_width={beam_width}: beam search needs a mixture-output model "
                                 f"(output: gmm); {self.name} has output {self.output!r}")
            self.beam_width = 1
        else:
            self.beam_width = _check_beam(beam_width, 1, self.n_mixtures, self.t_out)

    def __repr__(self) -> str:
        return (f"{type(self).__name__}({self.name!r}, layout={self.layout}, fps={self.fps:g}, t_in={self.t_in}, "
                f"t_out={self.t_out}, beam_width={self.beam_width})")


class TorchPredictor(_Common):
    """A :class:`~hriml.models.pose_forecaster.PoseForecaster` behind the :class:`Predictor` protocol (eager).

    ``beam_width`` (mixture models only): ``None`` = the model config's ``beam_width``; 1 = the model's point
    forecast (``forward``: the mixture mean fed back, as ``hriml-evaluate`` scores it). ``threads`` calls
    ``torch.set_num_threads`` (process-wide) when given.
    """

    backend = "torch"

    def __init__(self, forecaster, fps: float, name: str = "", config: dict | None = None,
                 beam_width: int | None = None, threads: int | None = None, source: str | None = None):
        import torch  # checkpoints only: an ONNX model runs without torch

        from hriml.models.seq2seq import count_parameters  # pulls torch: checkpoints only

        if threads is not None:
            torch.set_num_threads(int(threads))
        self.threads = threads
        self.forecaster = forecaster.eval()
        net = forecaster.net
        self.layout, self.n_joints = forecaster.layout, forecaster.n_joints
        self.fps, self.t_in, self.t_out = float(fps), int(forecaster.t_in), int(forecaster.t_out)
        self.name, self.source = name, source
        self.config = dict(config or {})
        self.output = getattr(net, "output", "point")
        self.n_mixtures = int(getattr(net, "n_mixtures", 1))
        self.n_params = count_parameters(net)
        self.torch_version = torch.__version__
        self._set_beam_width(beam_width)

    @classmethod
    def from_checkpoint(cls, path: str | Path, beam_width: int | None = None, threads: int | None = None):
        from hriml.training.checkpoint import load_forecast_module  # pulls torch and lightning: checkpoints only

        module = load_forecast_module(path)
        hp = module.hparams
        return cls(module.forecaster, fps=hp.fps, name=hp.name, config=dict(hp.net), beam_width=beam_width,
                   threads=threads, source=str(path))

    def _forward(self, x: np.ndarray) -> np.ndarray:
        import torch  # checkpoints only: an ONNX model runs without torch

        with torch.inference_mode():
            return self.forecaster(torch.from_numpy(x)).numpy()

    raw = _forward  # unchecked: a prepared (B, T, J, 3) float32 array, all T frames used

    def _beams(self, x: np.ndarray, width: int, top_k: int):
        import torch  # checkpoints only: an ONNX model runs without torch

        with torch.inference_mode():
            traj, scores = self.forecaster.beam_search(torch.from_numpy(x), beam_width=width, top_k=top_k)
        return traj.numpy(), scores.numpy()

    def as_module(self):
        """The ``torch.nn.Module`` :func:`~hriml.training.evaluation.evaluate_forecaster` takes: the
        forecaster itself, so a checkpoint's evaluation numbers are those of the module."""
        return self.forecaster


# --------------------------------------------------------------------------------------------------------
# ONNX Runtime backend

make_session_options = session_options  # the name the exporter and the benchmarks use


def _open_session(path: Path, threads: int | None, what: str = "ONNX file", providers=None):
    return open_session(path, threads, providers, what)


# the graph interface of hriml-export's 3D pose CNN (hriml.runtime.export_pose3d), for files without metadata
_POSE3D_INTERFACE = (["image"], ["heatmaps", "pafs", "locmaps"])


def _other_hriml_models() -> dict[str, tuple[str, str]]:
    """``hriml.kind`` of every other hriml ONNX export -> (what it is, what loads it)."""
    return {
        kinds.ACTION_CLASSIFIER: ("an hriml action classifier", "run it with onnxruntime on rows of "
                      "hriml.models.action.features_2d, or give its .pt checkpoint to "
                      "hriml.perception.chain.PerceptionChain(action=...)"),
        kinds.POSE3D: ("an hriml 3D pose CNN", "load it with hriml.perception.chain.PerceptionChain(cnn=<this file>)"),
        kinds.QTC_HMM: ("an hriml QTC HMM classifier", "load it with hriml.qsr.hmm_onnx.OnnxQTCClassifier"),
    }


def _graph_interface(session) -> tuple[list[str], list[str]]:
    return [i.name for i in session.get_inputs()], [o.name for o in session.get_outputs()]


def _refuse_other_models(cmap: dict[str, str], session, path: Path | str, forecaster_kind: str) -> None:
    """Raise naming what the file is when it is another hriml model: by its ``hriml.kind``, or, for a 3D pose
    CNN exported without metadata, by its graph interface (when ``session`` is given)."""
    kind = cmap.get(f"{META_PREFIX}kind")
    if kind is None and session is not None and _graph_interface(session) == _POSE3D_INTERFACE:
        what, how = _other_hriml_models()[kinds.POSE3D]
        raise ValueError(f"{path}: is {what} (input 'image', outputs heatmaps, pafs, locmaps; exported without "
                         f"hriml metadata), not a pose forecaster; {how}")
    if kind is None or kind == forecaster_kind:
        return
    others = _other_hriml_models()
    if kind in others:
        what, how = others[kind]
        raise ValueError(f"{path}: is {what} (kind {kind!r}), not a pose forecaster (kind {forecaster_kind!r}); "
                         f"{how}")
    raise ValueError(f"{path}: an hriml model of kind {kind!r}, not a pose forecaster (kind {forecaster_kind!r})")


def read_metadata(session_or_map, path: Path | str) -> dict[str, str]:
    """The ``hriml.*`` metadata of a session (or a ``custom_metadata_map``), prefix stripped.

    Names the first missing required key; says what the file is when it is another hriml model (the action
    classifier, the 3D pose CNN, a QTC HMM classifier) and that it has no hriml metadata when it has none.
    """
    session = None if isinstance(session_or_map, dict) else session_or_map
    cmap = session_or_map if session is None else session.get_modelmeta().custom_metadata_map
    _refuse_other_models(cmap, session, path, kinds.FORECASTER)
    meta = {k[len(META_PREFIX):]: v for k, v in cmap.items() if k.startswith(META_PREFIX)}
    if not meta:
        raise ValueError(f"{path}: no hriml metadata (missing key {META_PREFIX}format_version): not an ONNX file "
                         f"written by hriml-export, so it cannot be used as a pose forecaster")
    for key in REQUIRED_METADATA:
        if key not in meta:
            raise ValueError(f"{path}: hriml metadata incomplete: missing key {META_PREFIX}{key}")
    try:
        version = int(meta["format_version"])
    except ValueError:
        raise ValueError(f"{path}: {META_PREFIX}format_version must be an integer, got "
                         f"{meta['format_version']!r}") from None
    if version > FORMAT_VERSION:
        raise ValueError(f"{path}: hriml ONNX format version {version} is newer than this hriml reads "
                         f"({FORMAT_VERSION}); upgrade hriml")
    return meta


class _TensorAdapter:
    """``evaluate_forecaster``'s view of an :class:`OnnxPredictor`: torch tensors in and out."""

    training = False

    def __init__(self, predictor: OnnxPredictor):

        self.predictor = predictor
        self.net = SimpleNamespace(output=predictor.output, beam_width=predictor.beam_width,
                                   n_mixtures=predictor.n_mixtures, t_out=predictor.t_out)

    def eval(self):
        return self

    def __call__(self, past):
        import torch  # checkpoints only: an ONNX model runs without torch

        return torch.from_numpy(self.predictor._forward(self.predictor._window(past.detach().cpu().numpy(),
                                                                                None)[0]))

    def beam_search(self, past, beam_width: int, top_k: int = 1):
        import torch  # checkpoints only: an ONNX model runs without torch

        traj, scores = self.predictor.predict_beams(past.detach().cpu().numpy(), top_k=top_k,
                                                    beam_width=beam_width)
        if traj.ndim == 4:  # a single window came back without its batch axis
            traj, scores = traj[None], scores[None]
        return torch.from_numpy(traj), torch.from_numpy(scores)


def _parse_meta(meta: dict[str, str], path: Path) -> dict:
    try:
        out = dict(
            kind=meta["kind"], role=meta["role"], name=meta["name"], layout=meta["layout"],
            joints=json.loads(meta["joints"]), fps=float(meta["fps"]), t_in=int(meta["t_in"]),
            t_out=int(meta["t_out"]), canonicalize=meta["canonicalize"],
            scale=np.asarray(json.loads(meta["scale"]), dtype=np.float32).reshape(3),
            output=meta["output"], config=json.loads(meta["config"]),
        )
    except (ValueError, TypeError, KeyError) as e:
        raise ValueError(f"{path}: unreadable hriml metadata ({type(e).__name__}: {e})") from None
    try:
        lay = get_layout(out["layout"])
    except KeyError as e:
        raise ValueError(f"{path}: {e.args[0]}") from None
    if list(lay.joints) != list(out["joints"]):
        raise ValueError(f"{path}: the model's joints {out['joints']} differ from layout {lay.name} "
                         f"{list(lay.joints)} in this hriml version")
    out["layout"] = lay.name
    return out


class OnnxPredictor(_Common):
    """An ONNX file written by ``hriml-export`` behind the :class:`Predictor` protocol (ONNX Runtime, CPU).

    ``threads``: ORT intra-op threads (``None``: ORT's default); inter-op threads are 1 and all graph
    optimisations are on (:func:`make_session_options`). ``beam_width`` as in :class:`TorchPredictor`; for a
    mixture model with a width above 1 the sidecar encoder and decoder-step graphs are loaded and the beam
    loop runs in NumPy. ``session`` is the forecaster graph's ``InferenceSession``; ``ort_version`` and
    ``threads`` go beside any timing. ``providers``: ORT's execution providers (``None``: the CPU; ``"cuda"``,
    ``"tensorrt"`` or ORT's names where installed; :func:`hriml.onnx_sessions.check_providers`).
    """

    backend = "onnxruntime"

    def __init__(self, path: str | Path, threads: int | None = None, beam_width: int | None = None,
                 providers=None):
        import onnxruntime as ort  # ONNX models only: a checkpoint needs no onnxruntime

        path = Path(str(path)).expanduser()
        if not path.is_file():
            raise FileNotFoundError(f"{path}: no such ONNX file")
        self.path, self.source = path, str(path)
        self.threads, self.providers = threads, providers
        self.ort_version = ort.__version__
        self.session = _open_session(path, threads, providers=providers)
        self.metadata = read_metadata(self.session, path)
        m = _parse_meta(self.metadata, path)
        if m["role"] != "forecaster":
            raise ValueError(f"{path}: this is the {m['role']} graph of a beam-search export; open the "
                             f"forecaster file {self.metadata.get('forecaster', '<stem>.onnx')} instead")
        self.name, self.layout, self.fps = m["name"], m["layout"], m["fps"]
        self.t_in, self.t_out = m["t_in"], m["t_out"]
        self.n_joints = get_layout(self.layout).n_joints
        self.canonicalize, self.scale, self.output = m["canonicalize"], m["scale"], m["output"]
        self.config = m["config"]
        self.n_mixtures = int(self.config.get("n_mixtures", 1)) if self.output == "gmm" else 1
        self.n_params = int(self.metadata["n_params"]) if "n_params" in self.metadata else None
        inputs = {i.name: i for i in self.session.get_inputs()}
        if "past" not in inputs or len(inputs["past"].shape) != 4 or inputs["past"].shape[2:] != [self.n_joints, 3]:
            got = {k: v.shape for k, v in inputs.items()}
            raise ValueError(f"{path}: expected graph input 'past' shaped (batch, time, {self.n_joints}, 3), "
                             f"found inputs {got}")
        self._out_name = self.session.get_outputs()[0].name
        self.encoder_session = self.decoder_session = None
        self._set_beam_width(beam_width)
        if self._use_beam:
            self._load_beam_graphs()

    # -- graphs ------------------------------------------------------------------------------------------
    def _load_beam_graphs(self) -> None:
        if self.encoder_session is not None:
            return
        sessions = {}
        for role in ("encoder", "decoder_step"):
            rel = self.metadata.get(f"beam.{role}")
            if not rel:
                raise ValueError(f"{self.path}: beam search needs the {role} graph, but the metadata names none "
                                 f"(missing key {META_PREFIX}beam.{role}); re-export with hriml-export")
            p = self.path.parent / rel
            if not p.is_file():
                raise FileNotFoundError(f"{p}: the {role} graph of {self.path.name} is missing (it is written "
                                        f"next to it by hriml-export)")
            sess = _open_session(p, self.threads, f"{role} graph", self.providers)
            meta = read_metadata(sess, p)
            if meta.get("role") != role or meta.get("export_id") != self.metadata.get("export_id"):
                raise ValueError(f"{p}: not the {role} graph exported together with {self.path.name} "
                                 f"(role {meta.get('role')!r}, export id {meta.get('export_id')!r} vs "
                                 f"{self.metadata.get('export_id')!r})")
            sessions[role] = sess
        self.encoder_session, self.decoder_session = sessions["encoder"], sessions["decoder_step"]
        self._enc_outputs = [o.name for o in self.encoder_session.get_outputs()]
        self._dec_inputs = [i.name for i in self.decoder_session.get_inputs()]
        self._dec_outputs = [o.name for o in self.decoder_session.get_outputs()]

    def _forward(self, x: np.ndarray) -> np.ndarray:
        return self.session.run([self._out_name], {"past": x})[0]

    def raw(self, x: np.ndarray) -> np.ndarray:
        """Unchecked forecaster graph call: ``x`` a C-contiguous float32 ``(B, T, J, 3)``; all T frames used."""
        return self.session.run([self._out_name], {"past": x})[0]

    def _step(self, y_prev, s_prev, enc_states, keys):
        feeds = {"y_prev": y_prev, "s_prev": s_prev, "enc_states": enc_states, "keys": keys}
        out = self.decoder_session.run(self._dec_outputs, {k: feeds[k] for k in self._dec_inputs})
        d = dict(zip(self._dec_outputs, out))
        return d["logits"], d["means"], d["log_scales"], d["s"]

    def _beams(self, x: np.ndarray, width: int, top_k: int):
        self._load_beam_graphs()
        enc = dict(zip(self._enc_outputs, self.encoder_session.run(self._enc_outputs, {"past": x})))
        traj, scores = beam_search_numpy(enc, self._step, width, top_k, self.n_mixtures, self.t_out)
        B, K = traj.shape[:2]
        traj = traj.reshape(B, K, self.t_out, self.n_joints, 3)
        return from_body_numpy(traj, enc["origin"], enc["rot"], self.scale).astype(np.float32), scores

    def as_module(self):
        """A torch-tensor adapter for :func:`~hriml.training.evaluation.evaluate_forecaster`:
        ``__call__(past) -> future``, ``beam_search(past, beam_width, top_k)``, ``eval()``, ``net.output``."""
        return _TensorAdapter(self)


# --------------------------------------------------------------------------------------------------------

def _kind_of(path: Path) -> str:
    suffix = path.suffix.lower()
    if suffix == ".onnx":
        return "onnx"
    if suffix in (".ckpt", ".pt", ".pth"):
        return "ckpt"
    return "ckpt" if zipfile.is_zipfile(path) else "onnx"  # torch.save writes a zip archive


def load_predictor(path: str | Path, backend: str | None = None, threads: int | None = None,
                   beam_width: int | None = None, providers=None) -> Predictor:
    """Open a checkpoint (``.ckpt`` -> :class:`TorchPredictor`) or an ``hriml-export`` ONNX file
    (``.onnx`` -> :class:`OnnxPredictor`, on ``providers``: ``None`` the CPU, else e.g. ``["cuda", "cpu"]``), or
    a registered MLflow model (``models:/<name>@candidate``, ``models:/<name>/<version>``, ``runs:/...``: its
    ``.onnx`` is downloaded, :mod:`hriml.runtime.mlflow_models`).
    ``backend`` (``"torch"`` / ``"onnxruntime"``), when given, must match the file. Clear errors for a missing
    file, an unreadable or foreign file, missing metadata, a checkpoint of another model and a provider that is
    not installed.
    """
    if is_model_uri(path):  # models:/<name>@<alias>, models:/<name>/<version>, runs:/<run>/<path>
        return OnnxPredictor(download_model(path), threads=threads, beam_width=beam_width, providers=providers)
    p = Path(str(path)).expanduser()
    if not p.exists():
        if p.suffix.lower() == ".onnx":
            raise FileNotFoundError(f"{p}: no such ONNX file")
        if p.suffix.lower() in (".ckpt", ".pt", ".pth"):
            raise FileNotFoundError(f"ckpt={p}: no such checkpoint file")
        raise FileNotFoundError(f"{p}: no such file (expected a .ckpt checkpoint from hriml-train or an .onnx "
                                f"file from hriml-export)")
    if p.is_dir():
        raise ValueError(f"{p}: is a folder; expected a .ckpt or .onnx file")
    if backend not in (None, "torch", "onnxruntime"):
        raise ValueError(f"backend must be 'torch', 'onnxruntime' or None (from the file), got {backend!r}")
    kind = _kind_of(p)
    if kind == "ckpt":
        if backend == "onnxruntime":
            raise ValueError(f"{p}: backend 'onnxruntime' needs an ONNX file; export the checkpoint first "
                             f"(hriml-export ckpt={p})")
        return TorchPredictor.from_checkpoint(p, beam_width=beam_width, threads=threads)
    if backend == "torch":
        raise ValueError(f"{p}: backend 'torch' needs a .ckpt checkpoint, this is an ONNX file")
    return OnnxPredictor(p, threads=threads, beam_width=beam_width, providers=providers)
