"""``hriml-evaluate ckpt=<path>``: a trained forecaster and the baselines on synthetic or a user's data.

Examples::

    hriml-evaluate ckpt=outputs/train/<run>/checkpoints/best.ckpt
    hriml-evaluate ckpt=... data=bvh 'data.paths=[../shared/data/mocap]' data.joint_map=auto
    hriml-evaluate ckpt=... data=csv 'data.paths=[recording.csv]'

``ckpt`` may also be an ONNX file written by ``hriml-export`` (``ckpt=<run>/export/<model>.onnx``): the model
then runs on ONNX Runtime through the same :class:`~hriml.runtime.predictor.Predictor` protocol, with the same
metrics, tables and figures (``threads`` sets ORT's intra-op threads too).

The checkpoint fixes frame rate, window lengths and joint layout; the data are resampled and mapped to them.
Writes ``summary.{csv,md}``, ``metrics.{csv,json}`` and ``figures/`` into ``out_dir`` (default: the run folder);
with ``animate=true`` also ``animations/window_<i>.gif`` (:mod:`hriml.training.animation`) for the windows of
``animate_windows`` (default: the first window of each file or sequence, at most four).
"""

from __future__ import annotations

import json
import logging
import time
from pathlib import Path

import hydra
import torch
from hydra.core.hydra_config import HydraConfig
from hydra.utils import instantiate
from omegaconf import DictConfig, OmegaConf

from hriml.apps._cli import check_config_types, fast_help, user_errors
from hriml.files import atomic_write_text
from hriml.runtime.predictor import load_predictor
from hriml.training.animation import choose_windows, write_window_gifs
from hriml.training.evaluation import evaluate_forecaster, plot_results, write_results
from hriml.training.tracking import log_run

log = logging.getLogger("hriml.evaluate")

EVALUATE_TYPES = {"ckpt": str, "threads": (int, type(None)), "radius": float, "beam_width": (int, type(None)),
                  "split": str, "animate": bool, "mlflow": bool}


def evaluate(cfg: DictConfig) -> dict:
    check_config_types(cfg, EVALUATE_TYPES)
    # every mandatory key (data.paths of data=bvh / csv) is checked before the model is loaded
    data_cfg = OmegaConf.to_container(cfg.data, resolve=True, throw_on_missing=True)
    threads = int(cfg.threads) if cfg.get("threads") else None
    if threads:
        torch.set_num_threads(threads)
    # a .ckpt -> PyTorch (the module itself is evaluated), an .onnx from hriml-export -> ONNX Runtime
    model = load_predictor(cfg.ckpt, threads=threads)  # name, fps, t_in, t_out, layout: the model's
    # the checkpoint decides the model's rate, window and layout
    data_cfg.update(fps=model.fps, past_s=model.t_in / model.fps, future_s=model.t_out / model.fps, layout=model.layout)
    dm = instantiate(data_cfg, _convert_="all")
    ds = dm.dataset(cfg.split)
    windows = _animation_windows(cfg, ds)  # a bad animate_windows fails before the evaluation
    if cfg.out_dir:
        out = Path(cfg.out_dir)
    else:
        out = Path(HydraConfig.get().runtime.output_dir)
    out.mkdir(parents=True, exist_ok=True)
    atomic_write_text(out / "config.yaml", OmegaConf.to_yaml(cfg, resolve=True))
    beam = cfg.beam_width if cfg.beam_width is not None else model.config.get("beam_width")
    t0 = time.perf_counter()
    result = evaluate_forecaster(model.as_module(), ds, dm.fps, radius=cfg.radius, beam_width=beam)
    source = data_cfg["source"]
    files = data_cfg.get("paths") or []
    extra = {"ckpt": str(cfg.ckpt), "model": model.name, "n_params": model.n_params, "backend": model.backend,
             "source": source, "files": [str(f) for f in files], "split": cfg.split, "layout": model.layout,
             "sequences": [s.source or s.subject for s in dm.splits[cfg.split]], "seconds": time.perf_counter() - t0}
    title = cfg.title or f"{model.name} on {source} ({cfg.split})"
    metrics = write_results(result, out, dm.fps, extra, title=title)
    if cfg.figures:
        plot_results(result, out / "figures", model.layout, dm.fps)
    if windows:
        _animate(model, beam, ds, result, windows, out / "animations", dm.fps)
    if cfg.get("mlflow", True):
        metrics = _log_evaluation(cfg, model, metrics, out, title)
    log.info("%s\n%s", title, (out / "summary.md").read_text().split("\n\n", 1)[-1])
    log.info("results in %s", out)
    return metrics


def model_run_id(ckpt: str) -> str | None:
    """The MLflow run that made the model ``ckpt``: a registered model version's run, a ``runs:/`` URI's run, or
    the ``mlflow_run_id`` in the ``metrics.json`` of a checkpoint's (or an export's) run folder."""
    if ckpt.startswith("runs:/"):
        return ckpt[len("runs:/"):].split("/", 1)[0]
    if ckpt.startswith("models:/"):
        import mlflow  # heavy: only a model URI needs the registry

        ref = ckpt[len("models:/"):]
        client = mlflow.MlflowClient()
        name, _, rest = ref.partition("@") if "@" in ref else ref.partition("/")
        version = client.get_model_version_by_alias(name, rest) if "@" in ref else client.get_model_version(name, rest)
        return version.run_id
    for folder in Path(ckpt).resolve().parents[:3]:  # <run>/checkpoints/best.ckpt or <run>/export/<model>.onnx
        metrics = folder / "metrics.json"
        if metrics.is_file():
            return json.loads(metrics.read_text()).get("mlflow_run_id")
    return None


def _log_evaluation(cfg: DictConfig, model, metrics: dict, out: Path, title: str) -> dict:
    """The evaluation as a run of experiment ``hriml-evaluate``: its data and model as parameters, the metrics,
    the files, and the tag ``hriml.model_run_id`` linking the run that made the model (when there is one)."""
    params = {"ckpt": str(cfg.ckpt), "model": model.name, "backend": model.backend, "split": cfg.split,
              **{f"data.{k}": v for k, v in OmegaConf.to_container(cfg.data, resolve=True).items()}}
    link = model_run_id(str(cfg.ckpt))
    rid = log_run("hriml-evaluate", title, metrics, what="evaluation", params=params,
                  tags={"hriml.model_run_id": link} if link else None,
                  files=[out / p for p in ("config.yaml", "metrics.json", "summary.md", "summary.csv",
                                           "per_joint.md", "per_file.md")],
                  figures=sorted((out / "figures").glob("*.png")))
    if rid:
        metrics["mlflow_run_id"] = rid
        atomic_write_text(out / "metrics.json", json.dumps(metrics, indent=2, default=float))
    return metrics


def _animation_windows(cfg: DictConfig, ds) -> list[int]:
    """The windows ``animate=true`` draws (none without it); ``animate_windows`` checked against ``ds``."""
    if not cfg.get("animate"):
        return []
    requested = cfg.get("animate_windows")
    if OmegaConf.is_config(requested):
        requested = OmegaConf.to_container(requested, resolve=True)
    return choose_windows(requested, len(ds), ds.sequence_indices())


def _animate(model, beam, ds, result: dict, windows: list[int], out: Path, fps: float) -> None:
    """One GIF per window: past, truth and forecast (and, for a mixture model under beam search, its beams)."""
    ex = result["examples"]
    beams = None
    if model.output == "gmm" and beam and int(beam) > 1:
        top_k = min(int(beam), model.n_mixtures ** model.t_out)
        beams = model.predict_beams(ex["past"][windows], top_k=top_k, beam_width=int(beam))[0]
    seq = ds.sequence_indices()
    names = [f"{model.name}, window {w} ({ds.source_name(int(seq[w]))})" for w in windows]
    paths = write_window_gifs(ex, windows, out, model.layout, fps, beams=beams, names=names)
    log.info("animations: %s", ", ".join(str(p) for p in paths))


@fast_help("hriml-evaluate", "evaluate", "a trained forecaster (ckpt=<.ckpt | .onnx | models:/name@alias>) and the "
           "zero- / constant-velocity baselines on a data set (data=...)")
@hydra.main(config_path="../conf", config_name="evaluate", version_base="1.3")
@user_errors("hriml-evaluate")
def main(cfg: DictConfig) -> None:
    evaluate(cfg)


if __name__ == "__main__":
    main()
