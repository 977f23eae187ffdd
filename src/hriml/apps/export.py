"""``hriml-export ckpt=<path>``: a trained model to ONNX, with a parity check against PyTorch.

The kind of model is read from the file (one ``torch.load(weights_only=True)``):

- a pose forecaster (``hriml-train``, Lightning ``.ckpt``, kind ``hriml.pose_forecaster/1``):
  :func:`hriml.runtime.export.export_onnx`, default out ``<run>/export/<model>.onnx``;
- the 3D pose CNN (``hriml-train task=pose3d``, Lightning ``.ckpt``, kind ``hriml.pose3d/1``):
  :func:`hriml.runtime.export_pose3d.export_pose3d`, default out ``<run>/export/pose3d.onnx``;
- the action classifier (``hriml-train task=action``, ``action_classifier.pt``, kind
  ``hriml.action_classifier/1``): :func:`hriml.runtime.export_action.export_action`, default out
  ``<run>/export/action_classifier.onnx``;
- the QTC HMM classifier (``hriml-train task=qtc_hmm``, ``qtc_hmm.npz``): :func:`hriml.qsr.hmm_onnx.export_classifier`
  (the forward algorithm of all models in one graph), default out ``<run>/export/qtc_hmm.onnx``; its parity
  check is against the NumPy log-likelihoods with the tolerance of its float type (float64: 1e-6 absolute).

``<run>`` is the checkpoint's run folder (the parent of ``checkpoints/``, else the file's folder). Examples::

    hriml-export ckpt=outputs/train/<run>/checkpoints/best.ckpt            # -> <run>/export/<model>.onnx
    hriml-export ckpt=... out=deploy/forecaster.onnx tolerance=1e-5 'batch_sizes=[1,8,64]'
    hriml-export ckpt=outputs/train/<action run>/action_classifier.pt      # -> <run>/export/action_classifier.onnx
    hriml-export ckpt=outputs/train/<qtc_hmm run>/qtc_hmm.npz              # -> <run>/export/qtc_hmm.onnx

``tolerance`` and ``batch_sizes`` default to the forecaster's (``conf/export.yaml``); for the other kinds an
option left at its default means that kind's own (pose3d: 1e-4 and batches / image sizes (1, 256, 455),
(2, 128, 200), (3, 192, 320); action: 1e-5 on the logits and batches 1, 7, 64). ``lengths`` is for forecasters
only. Mixture (beam-search) forecasters also write ``<stem>.encoder.onnx`` and ``<stem>.decoder_step.onnx``
beside the file; see :mod:`hriml.runtime.export`. Every kind prints its parity table and, with ``mlflow=true``
and ``<run>/metrics.json`` naming an ``mlflow_run_id``, logs the file to that MLflow run (``onnx/``). A parity
failure, a bad checkpoint or a bad option ends with one line ``hriml-export: error: ...`` and exit code 2, and
leaves no file behind.

Hand-written: the kind dispatch and the option defaults; the exports are the runtime modules named above.
"""

from __future__ import annotations

import json
import logging
from itertools import cycle
from pathlib import Path

import hydra
import numpy as np
from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig, OmegaConf

from hriml import kinds
from hriml.apps._cli import fast_help, user_errors

log = logging.getLogger("hriml.export")

FORECAST_DEFAULTS = {"tolerance": 1e-4, "batch_sizes": [1, 3, 16]}  # conf/export.yaml
POSE3D_CHECKS = ((1, 256, 455), (2, 128, 200), (3, 192, 320))  # (batch, height, width)
KIND_DEFAULTS = {"pose3d": {"tolerance": 1e-4, "batch_sizes": [b for b, _, _ in POSE3D_CHECKS]},
                 "action": {"tolerance": 1e-5, "batch_sizes": [1, 7, 64]}}


def checkpoint_kind(path) -> str:
    """``"forecast"``, ``"pose3d"``, ``"action"`` or ``"qtc_hmm"`` for the model file at ``path``; a clear error
    otherwise."""
    if str(path).endswith(".npz"):
        from hriml.qsr.hmm import QTCClassifier  # scipy.special: only for a QTC file, keeps --help fast

        QTCClassifier.load(Path(str(path)).expanduser())  # a clear error for a wrong or corrupt file
        return "qtc_hmm"
    from hriml.training.checkpoint import load_checkpoint  # pulls torch: loaded when a file is checked, not for --help

    ACTION_KIND, FORECAST_KIND, POSE3D_KIND = kinds.ACTION_CLASSIFIER, kinds.FORECASTER, kinds.POSE3D
    expected = (f"expected a checkpoint of hriml-train: a forecaster or 3D pose CNN Lightning checkpoint "
                f"(hyper_parameters kind {FORECAST_KIND!r} or {POSE3D_KIND!r}) or an action classifier file "
                f"(kind {ACTION_KIND!r})")
    try:
        ckpt = load_checkpoint(path)  # FileNotFoundError / ValueError naming the file
    except ValueError as e:
        raise ValueError(f"{e}; {expected}") from None
    if ckpt.get("kind") == ACTION_KIND:
        return "action"
    hp = ckpt.get("hyper_parameters")
    found = hp.get("kind") if isinstance(hp, dict) else ckpt.get("kind")
    by_kind = {FORECAST_KIND: "forecast", POSE3D_KIND: "pose3d"}
    if isinstance(hp, dict) and found in by_kind:
        return by_kind[found]
    raise ValueError(f"ckpt={Path(str(path)).expanduser()}: unknown model kind {found!r}; {expected}")


def _user_set(cfg: DictConfig, key: str) -> bool:
    """Whether ``key`` was given on the command line (Hydra app), else whether it differs from the default."""
    try:
        overrides = HydraConfig.get().overrides.task
    except ValueError:  # composed outside a Hydra app (tests, notebooks)
        value = cfg[key]
        return (OmegaConf.to_container(value) if OmegaConf.is_config(value) else value) != FORECAST_DEFAULTS[key]
    return any(o.lstrip("+~").split("=", 1)[0] == key for o in overrides)


def _out_path(cfg: DictConfig, name: str) -> Path:
    from hriml.runtime.export import default_export_path  # pulls torch: keeps --help fast

    out = default_export_path(cfg.ckpt, name) if cfg.out is None else Path(str(cfg.out)).expanduser()
    if out.is_dir():
        out = out / f"{name}.onnx"
    if out.suffix != ".onnx":
        raise ValueError(f"out={out}: the export file must end in .onnx")
    return out.resolve()


def _options(cfg: DictConfig, kind: str) -> tuple[float, list[int]]:
    if cfg.lengths is not None:
        raise ValueError(f"lengths={cfg.lengths}: input lengths are for forecasters only; ckpt={cfg.ckpt} is a "
                         f"{kind} model")
    tol = float(cfg.tolerance) if _user_set(cfg, "tolerance") else KIND_DEFAULTS[kind]["tolerance"]
    if not (tol >= 0 and np.isfinite(tol)):
        raise ValueError(f"tolerance must be a finite number >= 0, got {cfg.tolerance!r}")
    if int(cfg.opset) != cfg.opset or not 14 <= int(cfg.opset) <= 20:
        raise ValueError(f"opset must be an integer in 14..20, got {cfg.opset!r}")
    bs = OmegaConf.to_container(cfg.batch_sizes, resolve=True) if _user_set(cfg, "batch_sizes") else None
    bs = KIND_DEFAULTS[kind]["batch_sizes"] if bs is None else bs
    if not isinstance(bs, (list, tuple)) or not bs or any(int(b) != b or b < 1 for b in bs):
        raise ValueError(f"batch_sizes must be a list of positive integers, got {bs!r}")
    return tol, [int(b) for b in bs]


def _table(kind: str, ckpt, res: dict, columns: list[str]) -> str:
    """The parity report of a pose3d / action export: a header line and a markdown table (pandas)."""
    import pandas as pd  # the printed table only: keeps --help fast

    rows = [(*(k if isinstance(k, tuple) else (k,)), v) for k, v in res["parity"].items()]
    df = pd.DataFrame(rows, columns=[*columns, "max abs(ORT - PyTorch)"])
    head = (f"exported {kind} ({res['nodes']} nodes) to {res['path']} from {ckpt}\n"
            f"parity (tolerance {res['tolerance']:g}), max {res['max_error']:.2e}:")
    tail = f"\nlogged to MLflow run {res['mlflow_run_id']}" if res.get("mlflow_run_id") else ""
    df["max abs(ORT - PyTorch)"] = [f"{v:.2e}" for v in df["max abs(ORT - PyTorch)"]]  # sizes stay integers
    return f"{head}\n{df.to_markdown(index=False, disable_numparse=True)}{tail}"


def _export_forecast(cfg: DictConfig):
    from hriml.runtime.export import export_onnx  # pulls torch: keeps --help fast

    batch_sizes = OmegaConf.to_container(cfg.batch_sizes, resolve=True) if cfg.batch_sizes is not None else (1, 3, 16)
    lengths = OmegaConf.to_container(cfg.lengths, resolve=True) if cfg.lengths is not None else None
    if not isinstance(batch_sizes, (list, tuple)) or (lengths is not None and not isinstance(lengths, (list, tuple))):
        raise ValueError(f"batch_sizes and lengths must be lists of integers, got {batch_sizes!r} and {lengths!r}")
    report = export_onnx(cfg.ckpt, out=cfg.out, opset=int(cfg.opset), tolerance=float(cfg.tolerance),
                         batch_sizes=batch_sizes, lengths=lengths, log_to_mlflow=bool(cfg.mlflow),
                         register=cfg.get("register"), alias=cfg.get("alias") or None)
    print(report.table(), flush=True)
    log.info("wrote %s", ", ".join(str(p) for p in report.files.values()))
    return report


def _export_pose3d(cfg: DictConfig) -> dict:
    from hriml.runtime.export_pose3d import export_pose3d  # pulls torch: keeps --help fast
    from hriml.training.pose3d_module import load_pose3d_net  # pulls torch and lightning: keeps --help fast

    tol, bs = _options(cfg, "pose3d")
    checks = tuple((b, h, w) for b, (_, h, w) in zip(bs, cycle(POSE3D_CHECKS)))
    out = _out_path(cfg, "pose3d")
    net = load_pose3d_net(cfg.ckpt)
    try:
        res = export_pose3d(net, out, tolerance=tol, opset=int(cfg.opset), checks=checks)
    except OSError as e:
        raise ValueError(f"out={out}: cannot write the export there ({type(e).__name__}: {e}); "
                         f"pass out=<writable path>.onnx") from None
    res["tolerance"] = tol
    return res


def _export_action(cfg: DictConfig) -> dict:
    from hriml.perception.operators import load_action_classifier  # torch for a .pt: keeps --help fast
    from hriml.runtime.export_action import export_action  # pulls torch: keeps --help fast

    tol, bs = _options(cfg, "action")
    out = _out_path(cfg, "action_classifier")
    return export_action(load_action_classifier(cfg.ckpt), out, tolerance=tol, opset=int(cfg.opset),
                         batch_sizes=bs, source=cfg.ckpt)


def _export_qtc_hmm(cfg: DictConfig) -> dict:
    import onnx  # heavy: only to count the exported graph's nodes

    from hriml.qsr.hmm import QTCClassifier  # scipy.special: keeps --help fast
    from hriml.qsr.hmm_onnx import export_classifier  # as above

    for key in ("tolerance", "batch_sizes"):
        if _user_set(cfg, key):
            raise ValueError(f"{key}: not an option for a QTC HMM classifier (its parity check uses fixed batches and "
                             f"the tolerance of its float type, hriml.qsr.hmm_onnx.TOLERANCES)")
    if cfg.lengths is not None:
        raise ValueError(f"lengths={cfg.lengths}: input lengths are for forecasters only")
    out = _out_path(cfg, "qtc_hmm")
    path = export_classifier(QTCClassifier.load(Path(str(cfg.ckpt)).expanduser()), out)
    model = onnx.load(str(path))
    meta = {p.key: p.value for p in model.metadata_props}
    err = float(meta["hriml.parity_max_abs_error"])
    tol = json.loads(meta["hriml.tolerance"])["atol"]
    return {"path": path, "max_error": err, "parity": {"all checked batches": err}, "nodes": len(model.graph.node),
            "tolerance": tol}


def export(cfg: DictConfig):
    """Export ``cfg.ckpt`` by its kind; return the forecaster's :class:`~hriml.runtime.export.ExportReport`
    or, for pose3d / action, ``{"kind", "path", "max_error", "parity", "nodes", "tolerance", "mlflow_run_id"}``."""
    kind = checkpoint_kind(cfg.ckpt)
    if kind == "forecast":
        return _export_forecast(cfg)
    from hriml.runtime.export import log_export_to_mlflow  # pulls torch and mlflow: keeps --help fast

    if cfg.get("register"):
        raise ValueError(f"register={cfg.register}: only forecasters are registered as MLflow models; this "
                         f"checkpoint is a {kind} model (its ONNX file is logged as a run artifact)")
    res = {"pose3d": _export_pose3d, "action": _export_action, "qtc_hmm": _export_qtc_hmm}[kind](cfg)
    res["kind"], res["mlflow_run_id"] = kind, None
    if cfg.mlflow:
        res["mlflow_run_id"] = log_export_to_mlflow(Path(str(cfg.ckpt)).expanduser(), [res["path"]],
                                                    {"export/parity_max_abs": res["max_error"],
                                                     "export/nodes": float(res["nodes"])})
    columns = {"pose3d": ["batch", "height", "width"], "action": ["inputs", "batch"], "qtc_hmm": ["inputs"]}[kind]
    print(_table(kind, cfg.ckpt, res, columns), flush=True)
    log.info("wrote %s", res["path"])
    return res


@fast_help("hriml-export", "export", "a trained model (ckpt=...) as ONNX, refused unless ONNX Runtime matches "
           "PyTorch; a forecaster also as an MLflow model (register=<name>)")
@hydra.main(config_path="../conf", config_name="export", version_base="1.3")
@user_errors("hriml-export")
def main(cfg: DictConfig) -> None:
    export(cfg)


if __name__ == "__main__":
    main()
