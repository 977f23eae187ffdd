"""``--help`` of the Hydra command lines (issue 16): the config groups and options, read from the packaged folder
without composing a config, and without importing torch, Lightning or MLflow (the benchmark `hriml-bench
cold-start` times it)."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from hriml.apps._cli import config_groups

PROBE = r"""
import json, sys
sys.argv = [sys.argv[1], "--help"]
from importlib import import_module
main = import_module(f"hriml.apps.{sys.argv[0].split('-', 1)[1]}").main
try:
    main()
except SystemExit as e:
    code = e.code
heavy = sorted(m for m in ("torch", "lightning", "mlflow", "pandas") if m in sys.modules)
print(json.dumps({"code": code, "heavy": heavy}))
"""


@pytest.mark.parametrize("prog, groups", [("hriml-train", ["data", "model", "task", "experiment", "logger"]),
                                          ("hriml-export", [])])
def test_help_lists_the_groups_without_the_workbench(prog, groups):
    out = subprocess.run([sys.executable, "-c", PROBE, prog], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr[-2000:]
    text, result = out.stdout.rsplit("\n", 2)[0], json.loads(out.stdout.strip().splitlines()[-1])
    assert result == {"code": 0, "heavy": []}
    assert text.startswith(f"{prog}: ") and "Primary config" in text
    for g in groups:
        assert f"\n  {g}: " in text


def test_config_groups_are_the_folders_options():
    groups = config_groups()
    assert {"bvh", "cmu", "synthetic"} <= set(groups["data"]) and "simlpe" in groups["model"]
    assert set(groups["task"]) == {"forecast", "pose3d", "action", "qtc_hmm"}
