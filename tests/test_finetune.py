"""init_from: a run starts from another run's weights (synthetic pre-training, then real data; issue 14)."""

from __future__ import annotations

import pytest
import torch
from hydra import compose, initialize_config_module
from hydra.utils import instantiate

import hriml.apps.train as train_app
from hriml.training.checkpoint import init_from_checkpoint, load_forecast_module
from hriml.training.tasks import build_forecast_module

TINY = ["experiment=smoke", "logger=none", "evaluate.figures=false", "callbacks.progress_bar.refresh_rate=0",
        "data.synthetic.n_subjects=3", "data.synthetic.duration_s=12.0", "data.synthetic.val_subjects=[S02]",
        "data.synthetic.test_subjects=[S03]", "trainer.max_steps=4", "trainer.val_check_interval=2"]


def _cfg(*overrides):
    with initialize_config_module("hriml.conf", version_base="1.3"):
        return compose("train", overrides=[*TINY, *overrides])


@pytest.fixture(scope="module")
def pretrained(tmp_path_factory):
    run = tmp_path_factory.mktemp("pre")
    train_app.train(_cfg(f"+run_dir={run}", "seed=3"))
    return run / "checkpoints" / "best.ckpt"


def _module(cfg):
    dm = instantiate(cfg.data, _convert_="all")
    dm.setup("fit")
    return build_forecast_module(cfg, dm)


def test_init_from_takes_the_weights_and_the_scale(pretrained):
    module = init_from_checkpoint(_module(_cfg("seed=4")), pretrained)
    source = load_forecast_module(pretrained)
    assert all(torch.equal(a, b) for a, b in zip(module.state_dict().values(), source.state_dict().values()))
    assert list(module.hparams["scale"]) == list(source.hparams["scale"])


def test_init_from_another_model_names_what_differs(pretrained):
    with pytest.raises(ValueError, match=r"init_from=.*best.ckpt: the checkpoint is another model "
                                         r"\(net\.attention.*net\.hidden_size: this run 360, checkpoint 40"):
        init_from_checkpoint(_module(_cfg("model=seq2seq_base")), pretrained)
    with pytest.raises(ValueError, match=r"layout: this run 'UPPER8', checkpoint 'INHARD17'"):
        init_from_checkpoint(_module(_cfg("data.layout=UPPER8")), pretrained)


def test_a_fine_tuning_run_trains_from_the_checkpoint(pretrained, tmp_path):
    metrics = train_app.train(_cfg(f"+run_dir={tmp_path / 'ft'}", f"init_from={pretrained}", "optim.lr=1e-12",
                                   "model.net.dropout=0.0"))
    # with a vanishing learning rate the fine-tuned model is the pretrained one: same test error
    pre = load_forecast_module(pretrained)
    ft = load_forecast_module(metrics["best_checkpoint"])
    assert all(torch.allclose(a, b, atol=1e-6) for a, b in zip(pre.state_dict().values(), ft.state_dict().values()))
    with pytest.raises(ValueError, match="init_from and ckpt_path together"):
        train_app.train(_cfg(f"+run_dir={tmp_path / 'ft'}", f"init_from={pretrained}", "ckpt_path=last"))
