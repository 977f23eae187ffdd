"""ONNX export: every Table 1 row exports and passes parity, metadata round trip, refusal beyond the
tolerance without a file, MLflow logging, and the hriml-export / hriml-evaluate apps end to end."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import onnx
import onnxruntime as ort
import pandas as pd
import pytest
import torch

import hriml.runtime.export as export_mod
from hriml.runtime.export import ParityError, export_onnx
from hriml.runtime.predictor import load_predictor
from hriml.skeleton import INHARD17
from test_predictor import FPS, T_IN, T_OUT, TABLE1, _root, build_module, tiny_checkpoint, tiny_export

SMALL_DATA = ["data.synthetic.n_subjects=5", "data.synthetic.sequences_per_subject=1", "data.synthetic.duration_s=20",
              "data.synthetic.val_subjects=[S04]", "data.synthetic.test_subjects=[S05]"]


def _run(module: str, args: list[str], env: dict, cwd: Path) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", module, *args], cwd=cwd, env=env, capture_output=True, text=True,
                          timeout=300)


@pytest.fixture(scope="module")
def env(tmp_path_factory) -> dict:
    tmp = tmp_path_factory.mktemp("mlflow_export")
    e = dict(os.environ, MLFLOW_TRACKING_URI=f"sqlite:///{tmp / 'mlflow.db'}", HYDRA_FULL_ERROR="0")
    e.pop("HRIML_DEBUG", None)
    return e


# --- every row ---------------------------------------------------------------------------------------------

@pytest.mark.parametrize("row", TABLE1)
def test_every_table1_row_exports_and_passes_parity(tmp_path_factory, row):
    ckpt, report = tiny_export(tmp_path_factory, row)
    assert report.path == ckpt.parent.parent / "export" / f"{row}.onnx" and report.path.is_file()
    # parity at batch sizes and lengths other than the export example (B=2, T=t_in)
    assert set(report.parity) == {(b, t) for b in (1, 3, 16) for t in (T_IN, T_IN + 7)}
    assert 0 <= report.max_error <= 1e-4 and report.seconds > 0
    gmm = row == "seq2seq_beam"
    assert set(report.files) == ({"forecaster", "encoder", "decoder_step"} if gmm else {"forecaster"})
    assert set(report.beam_parity) == (set(report.parity) if gmm else set())
    for role, path in report.files.items():
        model = onnx.load(str(path))
        onnx.checker.check_model(model)
        assert report.nodes[role] == len(model.graph.node) > 0 and report.nodes_ort[role] > 0
    model = onnx.load(str(report.path))
    dims = [[d.dim_param or d.dim_value for d in v.type.tensor_type.shape.dim] for v in
            (model.graph.input[0], model.graph.output[0])]
    assert dims == [["batch", "time", 17, 3], ["batch", T_OUT, 17, 3]]
    assert row in report.table() and "parity" in report.table()


def test_beam_graphs_are_an_encoder_and_one_decoder_step(beam_model):
    files = beam_model[1].files
    enc = ort.InferenceSession(str(files["encoder"]), providers=["CPUExecutionProvider"])
    dec = ort.InferenceSession(str(files["decoder_step"]), providers=["CPUExecutionProvider"])
    assert [i.name for i in enc.get_inputs()] == ["past"]
    assert [o.name for o in enc.get_outputs()] == ["y0", "enc_states", "s0", "origin", "rot", "keys"]
    assert [i.name for i in dec.get_inputs()] == ["y_prev", "s_prev", "enc_states", "keys"]
    assert [o.name for o in dec.get_outputs()] == ["logits", "means", "log_scales", "s"]
    # one decoder step of the torch network, at a row count (batch x beams) the export never saw
    module = build_module("seq2seq_beam")
    net = module.forecaster.net
    y, s = torch.randn(7, 51), torch.randn(1, 7, 8)
    e, k = torch.randn(7, T_IN + 2, 16), torch.randn(7, T_IN + 2, 8)
    with torch.no_grad():
        (lg, mu, ls), s_new = net.decode_step(y, s, e, k)
    got = dec.run(None, {"y_prev": y.numpy(), "s_prev": s.numpy(), "enc_states": e.numpy(), "keys": k.numpy()})
    for a, b in zip(got, (lg, mu, ls, s_new)):
        np.testing.assert_allclose(a, b.numpy(), atol=1e-5)


@pytest.fixture(scope="module")
def beam_model(tmp_path_factory):
    return tiny_export(tmp_path_factory, "seq2seq_beam")


# --- metadata ---------------------------------------------------------------------------------------------

def test_metadata_round_trip(tmp_path_factory):
    ckpt, report = tiny_export(tmp_path_factory, "seq2seq_beam")
    hp = torch.load(ckpt, weights_only=True)["hyper_parameters"]
    ids = set()
    for role, path in report.files.items():
        model = onnx.load(str(path))
        meta = {p.key: p.value for p in model.metadata_props}
        assert all(k.startswith("hriml.") for k in meta)
        assert meta["hriml.role"] == role and meta["hriml.format_version"] == "1"
        assert meta["hriml.kind"] == hp["kind"] and meta["hriml.name"] == hp["name"] == "seq2seq_beam"
        assert meta["hriml.layout"] == "INHARD17" and json.loads(meta["hriml.joints"]) == list(INHARD17.joints)
        assert float(meta["hriml.fps"]) == hp["fps"] and int(meta["hriml.t_in"]) == hp["t_in"]
        assert int(meta["hriml.t_out"]) == hp["t_out"] and meta["hriml.canonicalize"] == hp["canonicalize"]
        assert json.loads(meta["hriml.scale"]) == pytest.approx(list(hp["scale"]))
        assert json.loads(meta["hriml.config"]) == dict(hp["net"])
        assert meta["hriml.torch_version"] == torch.__version__ and meta["hriml.onnx_version"] == onnx.__version__
        assert int(meta["hriml.opset"]) == 17 == next(o.version for o in model.opset_import if o.domain == "")
        assert float(meta["hriml.tolerance"]) == 1e-4
        assert float(meta["hriml.parity_max_abs_m"]) == pytest.approx(report.max_error)
        assert set(json.loads(meta["hriml.parity"])["beam"]) == {f"B{b}_T{t}" for b, t in report.beam_parity}
        assert Path(meta["hriml.source_checkpoint"]) == ckpt.resolve()
        assert meta["hriml.beam.encoder"] == "seq2seq_beam.encoder.onnx"
        ids.add(meta["hriml.export_id"])
    assert len(ids) == 1  # the three graphs of one export
    p = load_predictor(report.path)
    assert (p.name, p.layout, p.fps, p.t_in, p.t_out, p.canonicalize, p.output, p.n_mixtures, p.beam_width) == \
        ("seq2seq_beam", "INHARD17", FPS, T_IN, T_OUT, hp["canonicalize"], "gmm", 5, 4)
    np.testing.assert_allclose(p.scale, hp["scale"])


# --- refusal -------------------------------------------------------------------------------------------------

def test_parity_failure_names_the_worst_difference_and_leaves_no_file(tmp_path_factory, tmp_path, monkeypatch):
    ckpt = tiny_checkpoint(_root(tmp_path_factory), "seq2seq_rc")
    real = export_mod._run_forecast

    def corrupt(session, x):
        y = real(session, x)
        if x.shape[0] == 3 and x.shape[1] == T_IN + 7:
            y[1, 3, INHARD17.index("r_wrist"), 2] += 0.02  # 2 cm off, one coordinate
        return y

    monkeypatch.setattr(export_mod, "_run_forecast", corrupt)
    out = tmp_path / "deploy" / "model.onnx"
    with pytest.raises(ParityError, match=r"differs from PyTorch by 0\.02 m > tolerance 0\.0001 m") as e:
        export_onnx(ckpt, out=out, log_to_mlflow=False)
    msg = str(e.value)
    assert "batch 3, T 19, sample 1, future_frame 4, joint r_wrist, axis z" in msg and "no file written" in msg
    assert e.value.worst == pytest.approx(0.02, abs=1e-4) and e.value.where["joint"] == "r_wrist"
    assert not out.exists() and (not out.parent.exists() or not list(out.parent.iterdir()))
    # an earlier good export at the same path stays as it was
    monkeypatch.setattr(export_mod, "_run_forecast", real)
    export_onnx(ckpt, out=out, log_to_mlflow=False)
    before = out.read_bytes()
    monkeypatch.setattr(export_mod, "_run_forecast", corrupt)
    with pytest.raises(ParityError):
        export_onnx(ckpt, out=out, log_to_mlflow=False)
    assert out.read_bytes() == before and sorted(p.name for p in out.parent.iterdir()) == ["model.onnx"]


def test_beam_parity_failure_writes_none_of_the_three_files(tmp_path_factory, tmp_path, monkeypatch):
    ckpt = tiny_checkpoint(_root(tmp_path_factory), "seq2seq_beam")
    real = export_mod._make_step

    def shifted(session):
        step = real(session)

        def bad(*a):
            logits, means, log_scales, s = step(*a)
            return logits, means + 0.01, log_scales, s
        return bad

    monkeypatch.setattr(export_mod, "_make_step", shifted)
    with pytest.raises(ParityError, match="encoder \\+ decoder_step, beam 4"):
        export_onnx(ckpt, out=tmp_path / "b.onnx", log_to_mlflow=False)
    assert list(tmp_path.iterdir()) == []


def test_bad_export_options(tmp_path_factory, tmp_path):
    ckpt = tiny_checkpoint(_root(tmp_path_factory), "seq2seq_rc")
    with pytest.raises(ValueError, match="must end in .onnx"):
        export_onnx(ckpt, out=tmp_path / "model.bin", log_to_mlflow=False)
    with pytest.raises(ValueError, match="tolerance must be a finite number >= 0"):
        export_onnx(ckpt, out=tmp_path / "m.onnx", tolerance=-1, log_to_mlflow=False)
    with pytest.raises(FileNotFoundError, match="no such checkpoint file"):
        export_onnx(tmp_path / "nope.ckpt", log_to_mlflow=False)


# --- MLflow ----------------------------------------------------------------------------------------------------

def test_export_is_logged_to_the_runs_mlflow_entry(tmp_path_factory, tmp_path, monkeypatch):
    from mlflow.tracking import MlflowClient

    uri = f"sqlite:///{tmp_path / 'mlflow.db'}"
    monkeypatch.setenv("MLFLOW_TRACKING_URI", uri)
    client = MlflowClient(tracking_uri=uri)
    exp = client.create_experiment("export-test", artifact_location=(tmp_path / "artifacts").as_uri())
    rid = client.create_run(exp).info.run_id
    ckpt = tiny_checkpoint(tmp_path / "runs", "seq2seq_rc")
    (ckpt.parent.parent / "metrics.json").write_text(json.dumps({"mlflow_run_id": rid}))
    report = export_onnx(ckpt)
    assert report.mlflow_run_id == rid
    assert [a.path for a in client.list_artifacts(rid, "onnx")] == ["onnx/seq2seq_rc.onnx"]
    assert client.get_run(rid).data.metrics["export/parity_max_abs_m"] == pytest.approx(report.max_error)
    # a run the store does not know: the export stands, with a warning
    (ckpt.parent.parent / "metrics.json").write_text(json.dumps({"mlflow_run_id": "0" * 32}))
    with warnings.catch_warnings(record=True) as w:
        warnings.simplefilter("always")
        report = export_onnx(ckpt, out=tmp_path / "again.onnx")
    assert report.path.is_file() and report.mlflow_run_id is None
    assert any("not logged to MLflow" in str(x.message) for x in w)


# --- the apps ------------------------------------------------------------------------------------------------

def test_hriml_export_and_evaluate_on_onnx_match_the_checkpoint(tmp_path, env):
    ckpt = tiny_checkpoint(tmp_path / "run", "seq2seq_t2v64")
    p = _run("hriml.apps.export", [f"ckpt={ckpt}", f"hydra.run.dir={tmp_path / 'hydra'}"], env, tmp_path)
    assert p.returncode == 0, p.stderr[-2000:]
    onnx_file = ckpt.parent.parent / "export" / "seq2seq_t2v64.onnx"
    assert onnx_file.is_file() and "parity, max |ORT - PyTorch|" in p.stdout and "forecaster" in p.stdout
    summaries = {}
    for tag, path in (("ckpt", ckpt), ("onnx", onnx_file)):
        out = tmp_path / f"eval_{tag}"
        p = _run("hriml.apps.evaluate", [f"ckpt={path}", *SMALL_DATA, f"out_dir={out}", "figures=false"], env,
                 tmp_path)
        assert p.returncode == 0, p.stderr[-2000:]
        summaries[tag] = pd.read_csv(out / "summary.csv").set_index("method")
        assert json.loads((out / "metrics.json").read_text())["backend"] == \
            ("torch" if tag == "ckpt" else "onnxruntime")
    a, b = summaries["ckpt"], summaries["onnx"]
    assert list(a.index) == list(b.index) == ["model", "zero_velocity", "constant_velocity"]
    assert list(a.columns) == list(b.columns)
    mp = [c for c in a.columns if c.startswith("mpjpe")]
    acc = [c for c in a.columns if c.startswith("acc")]
    np.testing.assert_allclose(a[mp].to_numpy(), b[mp].to_numpy(), atol=1e-2)  # mm
    np.testing.assert_allclose(a[acc].to_numpy(), b[acc].to_numpy(), atol=0.2)  # % (one joint at the radius)
    assert (a.loc["zero_velocity"] == b.loc["zero_velocity"]).all()


def test_hriml_export_refuses_a_bad_checkpoint(tmp_path, env):
    junk = tmp_path / "junk.ckpt"
    junk.write_text("not a checkpoint")
    p = _run("hriml.apps.export", [f"ckpt={junk}", f"hydra.run.dir={tmp_path / 'hydra'}"], env, tmp_path)
    assert p.returncode == 2
    assert p.stderr.strip().splitlines()[-1].startswith("hriml-export: error: ckpt=")
    assert "not a readable PyTorch checkpoint" in p.stderr and "Traceback" not in p.stderr
    assert not (tmp_path / "export").exists()


# --- issue 16: fewer operators per decoder step, one graph per idea (hriml-bench onnx-speed) ----------------

def test_the_chosen_forecaster_runs_fewer_operators_and_the_same_forecast(tmp_path_factory):
    from hriml.bench.onnx_speed import _variant, loop_graph
    from hriml.runtime.export import forecaster_graph, ort_optimized
    from hriml.training.checkpoint import load_forecast_module

    ckpt = tiny_checkpoint(_root(tmp_path_factory), "seq2seq_t2v64")
    fc = load_forecast_module(ckpt).forecaster.eval()
    graphs = {"before": forecaster_graph(_variant(fc, "before"), FPS), "now": forecaster_graph(fc, FPS),
              "loop": loop_graph(fc, FPS)}
    nodes = {k: len(ort_optimized(b).graph.node) for k, b in graphs.items()}
    assert nodes["now"] <= 0.75 * nodes["before"] and nodes["loop"] < nodes["now"]
    with torch.no_grad():
        for batch, length in [(1, T_IN), (3, T_IN + 7)]:
            x = export_mod.parity_poses("INHARD17", FPS, batch, length, seed=length)
            ref = _variant(fc, "before")(torch.from_numpy(x)).numpy()  # the committed forward in PyTorch
            np.testing.assert_allclose(fc(torch.from_numpy(x)).numpy(), ref, atol=1e-5)
            for name, b in graphs.items():
                got = ort.InferenceSession(b, providers=["CPUExecutionProvider"]).run(None, {"past": x})[0]
                np.testing.assert_allclose(got, ref, atol=1e-5, err_msg=name)


def test_hriml_bench_onnx_speed_writes_its_table(tmp_path_factory, tmp_path, capsys):
    from hriml.apps.bench import main

    ckpt = tiny_checkpoint(_root(tmp_path_factory), "seq2seq_t2v64")
    assert main(["onnx-speed", "--checkpoint", str(ckpt), "--calls", "5", "--warmup", "1", "--out",
                 str(tmp_path)]) == 0
    df = pd.read_csv(tmp_path / "onnx_speed.csv")
    assert list(df["idea"]) == ["before", "unstacked", "fused", "row", "encoder", "loop", "predict"]
    assert (df["ratio"] > 0).all() and (df["p50_ms"] <= df["p90_ms"]).all() and set(df["steps"]) == {T_OUT}
    assert (df["max_abs_vs_committed_m"].dropna() < 1e-5).all()
    assert df.set_index("idea").loc["row", "onnx_nodes_ort"] < df.set_index("idea").loc["before", "onnx_nodes_ort"]
    assert "Regenerate: `" in (tmp_path / "onnx_speed.md").read_text()
    assert main(["onnx-speed", "--checkpoint", str(tmp_path / "nope.ckpt")]) == 2
    assert "is not a file" in capsys.readouterr().err
