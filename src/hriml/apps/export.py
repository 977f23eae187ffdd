"""``hriml-export ckpt=<path>``: a trained forecaster to ONNX, with a parity check against PyTorch.

Examples::

    hriml-export ckpt=outputs/train/<run>/checkpoints/best.ckpt            # -> <run>/export/<model>.onnx
    hriml-export ckpt=... out=deploy/forecaster.onnx tolerance=1e-5 'batch_sizes=[1,8,64]'

Mixture (beam-search) models also write ``<stem>.encoder.onnx`` and ``<stem>.decoder_step.onnx`` beside the
file; see :mod:`hriml.runtime.export`. A parity failure, a bad checkpoint or a bad option ends with one line
``hriml-export: error: ...`` and exit code 2, and leaves no file behind.
"""

from __future__ import annotations

import logging

import hydra
from omegaconf import DictConfig, OmegaConf

from hriml.apps._cli import user_errors

log = logging.getLogger("hriml.export")


def export(cfg: DictConfig):
    from hriml.runtime.export import export_onnx

    batch_sizes = OmegaConf.to_container(cfg.batch_sizes, resolve=True) if cfg.batch_sizes is not None else (1, 3, 16)
    lengths = OmegaConf.to_container(cfg.lengths, resolve=True) if cfg.lengths is not None else None
    if not isinstance(batch_sizes, (list, tuple)) or (lengths is not None and not isinstance(lengths, (list, tuple))):
        raise ValueError(f"batch_sizes and lengths must be lists of integers, got {batch_sizes!r} and {lengths!r}")
    report = export_onnx(cfg.ckpt, out=cfg.out, opset=int(cfg.opset), tolerance=float(cfg.tolerance),
                         batch_sizes=batch_sizes, lengths=lengths, log_to_mlflow=bool(cfg.mlflow))
    print(report.table(), flush=True)
    log.info("wrote %s", ", ".join(str(p) for p in report.files.values()))
    return report


@hydra.main(config_path="../conf", config_name="export", version_base="1.3")
@user_errors("hriml-export")
def main(cfg: DictConfig) -> None:
    export(cfg)


if __name__ == "__main__":
    main()
