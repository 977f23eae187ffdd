"""hriml-bench forecast end to end on two rows and one horizon (few calls: this checks the tables, not speed)."""

import json
import subprocess
import sys

import pandas as pd
import pytest

from hriml.apps.bench import SUBCOMMANDS, main

WHAT = ["forecast", "cold-start", "replay", "mpc", "mpc-tracking", "pose3d", "humanoid", "multihuman", "tracker",
        "people-tracking", "qtc", "pose3d-reevaluate", "synthetic-stats", "pose3d-association", "onnx-speed",
        "passby-real"]


def test_bench_writes_side_by_side_tables(tmp_path, capsys):
    out = tmp_path / "runtime"
    rc = main(["forecast", "--rows", "seq2seq_rc", "seq2seq_beam", "--horizons", "330", "--calls", "20",
               "--warmup", "2", "--out", str(out)])
    assert rc == 0
    df = pd.read_csv(out / "latency.csv")
    assert list(df["model"]) == ["seq2seq_rc", "seq2seq_beam"] and set(df["steps"]) == {5}
    for col in ("torch_t1_p50_ms", "torch_t1_p99_ms", "ort_t1_p50_ms", "ort_tdef_p90_ms", "speedup_t1",
                "ort_t1_b64_per_s", "torch_tdef_b64_per_s", "onnx_nodes", "ort_raw_t1_p50_ms"):
        assert (df[col] > 0).all(), col
    assert (df["ort_t1_p50_ms"] <= df["ort_t1_p90_ms"]).all() and (df["ort_t1_p90_ms"] <= df["ort_t1_p99_ms"]).all()
    assert (df["parity_max_abs_m"] < 1e-4).all()
    env = json.loads((out / "environment.json").read_text())
    assert env["onnxruntime"] and env["torch"] and env["cpu"]
    assert "Regenerate: `hriml-bench forecast" in (out / "latency.md").read_text()
    assert (out / "latency.png").stat().st_size > 1000


def test_bench_refuses_a_missing_sweep(tmp_path, capsys):
    assert main(["forecast", "--sweep", str(tmp_path / "nope")]) == 2
    assert "is not a folder" in capsys.readouterr().err


def test_help_lists_every_subcommand_on_one_line(capsys):
    assert list(SUBCOMMANDS) == WHAT
    with pytest.raises(SystemExit) as e:
        main(["--help"])
    assert e.value.code == 0
    lines = capsys.readouterr().out.splitlines()
    width = len("pose3d-association") + 2  # the longest name and two spaces
    for what, (_, summary) in SUBCOMMANDS.items():
        assert [ln for ln in lines if ln.split()[:1] == [what]] == [f"  {what:<{width}}{summary}"]


@pytest.mark.parametrize("args", [[], ["bogus"], ["--rows"]])
def test_an_unknown_or_missing_subcommand_is_refused(args, capsys):
    with pytest.raises(SystemExit) as e:
        main(args)
    assert e.value.code == 2 and "<what>" in capsys.readouterr().err


@pytest.mark.parametrize("what", WHAT)
def test_each_subcommand_has_its_own_help(what, capsys):
    with pytest.raises(SystemExit) as e:
        main([what, "--help"])
    assert e.value.code == 0
    assert capsys.readouterr().out.startswith(f"usage: hriml-bench {what} ")


def test_the_top_level_help_imports_no_bench():
    code = ("import sys\nfrom hriml.apps.bench import main\ntry:\n    main(['--help'])\nexcept SystemExit:\n    pass\n"
            "print(sorted(m for m in sys.modules if m.startswith('hriml.bench.') or m in ('torch', 'pandas')))")
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, p.stderr
    assert p.stdout.splitlines()[-1] == "[]"
