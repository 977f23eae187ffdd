"""A recipe search tunes on the validation split, never on the test split (issue 14, item 5)."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import yaml

TINY = ["logger=none", "trainer.max_steps=20", "trainer.val_check_interval=10", "evaluate.figures=false",
        "data.synthetic.n_subjects=3", "data.synthetic.duration_s=12.0", "data.synthetic.val_subjects=[S02]",
        "data.synthetic.test_subjects=[S03]"]


def test_optuna_search_minimises_the_best_validation_score(tmp_path):
    env = dict(os.environ, HYDRA_FULL_ERROR="0")
    p = subprocess.run([sys.executable, "-m", "hriml.apps.train", "-m", "experiment=optuna_search", *TINY,
                        "hydra.sweeper.n_trials=2", f"hydra.sweep.dir={tmp_path / 'sweep'}"],
                       cwd=tmp_path, env=env, capture_output=True, text=True, timeout=600)
    assert p.returncode == 0, p.stderr[-3000:]
    result = yaml.safe_load((tmp_path / "sweep" / "optimization_results.yaml").read_text())
    assert set(result["best_params"]) == {"optim.lr", "model.net.hidden_size", "model.net.dropout",
                                          "model.net.time2vec"}
    jobs = [json.loads(f.read_text()) for f in sorted((tmp_path / "sweep").glob("*/metrics.json"))]
    assert len(jobs) == 2
    assert result["best_value"] == min(j["best_val_mpjpe_mm_1000"] for j in jobs)  # validation, not test
    assert all(j["best_val_mpjpe_mm_1000"] != j["model/mpjpe_mm_1000"] for j in jobs)
