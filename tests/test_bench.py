"""hriml-bench forecast end to end on two rows and one horizon (few calls: this checks the tables, not speed)."""

import json

import pandas as pd

from hriml.apps.bench import main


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
