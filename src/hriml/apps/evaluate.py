"""``hriml-evaluate ckpt=<path>``: a trained forecaster and the baselines on synthetic or a user's data.

Examples::

    hriml-evaluate ckpt=outputs/train/<run>/checkpoints/best.ckpt
    hriml-evaluate ckpt=... data=bvh 'data.paths=[../shared/data/mocap]' data.joint_map=auto
    hriml-evaluate ckpt=... data=csv 'data.paths=[recording.csv]'

``ckpt`` may also be an ONNX file written by ``hriml-export`` (``ckpt=<run>/export/<model>.onnx``): the model
then runs on ONNX Runtime through the same :class:`~hriml.runtime.predictor.Predictor` protocol, with the same
metrics, tables and figures (``threads`` sets ORT's intra-op threads too).

The checkpoint fixes frame rate, window lengths and joint layout; the data are resampled and mapped to them.
Writes ``summary.{csv,md}``, ``metrics.{csv,json}`` and ``figures/`` into ``out_dir`` (default: the run folder).
"""

from __future__ import annotations

import logging
import time
from pathlib import Path

import hydra
import torch
from hydra.core.hydra_config import HydraConfig
from hydra.utils import instantiate
from omegaconf import DictConfig, OmegaConf

from hriml.apps._cli import check_config_types, user_errors
from hriml.files import atomic_write_text
from hriml.runtime.predictor import load_predictor
from hriml.training.evaluation import evaluate_forecaster, plot_results, write_results

log = logging.getLogger("hriml.evaluate")

EVALUATE_TYPES = {"ckpt": str, "threads": (int, type(None)), "radius": float, "beam_width": (int, type(None)),
                  "split": str}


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
    log.info("%s\n%s", title, (out / "summary.md").read_text().split("\n\n", 1)[-1])
    log.info("results in %s", out)
    return metrics


@hydra.main(config_path="../conf", config_name="evaluate", version_base="1.3")
@user_errors("hriml-evaluate")
def main(cfg: DictConfig) -> None:
    evaluate(cfg)


if __name__ == "__main__":
    main()
