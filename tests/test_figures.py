"""Library code draws on Figure objects and never switches a user's matplotlib backend (issue 16): every figure of
a small run is drawn in a fresh process whose backend is not Agg, and afterwards the backend is the user's,
``matplotlib.pyplot`` was not imported (up to the modules that pull in Lightning, whose torchmetrics imports it) and
holds no figure; no module of the package imports pyplot or calls ``matplotlib.use``; figures are written
atomically, in the format of their suffix."""

from __future__ import annotations

import ast
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

import hriml
from hriml.tables import new_figure, save_figure

SRC = Path(hriml.__file__).parent

# every library figure on seeded inputs, then the state of matplotlib; argv[1]: the output folder
DRAW_EVERYTHING = r'''
import json, sys
from pathlib import Path
from types import SimpleNamespace
import numpy as np, pandas as pd, torch
out, rng = Path(sys.argv[1]), np.random.default_rng(0)

from hriml.training.evaluation import plot_results
N, TI, TO, J = 4, 6, 4, 8
past = rng.normal(size=(N, TI, J, 3)).cumsum(1) * 0.01
target = past[:, -1:] + rng.normal(size=(N, TO, J, 3)).cumsum(1) * 0.01
ex = {"past": past, "target": target, "model": target + 0.01, "zero_velocity": np.repeat(past[:, -1:], TO, 1)}
rows = [dict(method=m, step=k + 1, time_ms=1000 * (k + 1) / 15, mpjpe_mm=10.0 + k) for m in ("model", "zero_velocity")
        for k in range(TO)]
plot_results({"examples": ex, "per_step": pd.DataFrame(rows), "n_windows": N}, out / "eval", "UPPER8", 15.0)

from hriml.training.animation import window_animation
window_animation(past[0], target[0], target[0] + 0.01, "UPPER8", 15.0, beams=target[:2] + 0.02).save(out / "w.gif")

from hriml.sim import report
from hriml.sim.scenarios import RunRecord
t = np.arange(0, 6, 0.02)
hand = np.stack([np.sin(t), np.cos(t), 0.1 * t], 1)
recs = [RunRecord("hand_following", "medium", p, 0, {}, None, {"t": t, "hand": hand, "ee": hand + 0.01 * i,
                                                               "reference": hand, "t_move": 3.0})
        for i, p in enumerate(["zero_velocity", "seq2seq"])]
report.plot_hand_following(recs, out / "report" / "fig5.png", "medium")
tab = pd.DataFrame([dict(space=s, predictor=p, reaction_time_s=0.3, sd_s=0.02, true_time_s=0.5) for s in ("XY", "XZ")
                    for p in ("zero_velocity", "seq2seq")])
report.plot_reactions(tab, out / "report" / "reactions.png", "reaction times")

from hriml.sim.passby_replay import _figure
rec = pd.DataFrame({"timing": ["early", "late"] * 5, "lead_before_closest_s": rng.uniform(0, 8, 10)})
fr = pd.DataFrame({k: rng.gamma(2, 0.1, 50) for k in ("tracking_ms", "qtc_ms", "hmm_ms")})
(out / "passby").mkdir()
_figure(rec, fr, out / "passby" / "decision_lead.png")

from hriml.bench.people_tracking import plot_scene
scene = SimpleNamespace(pois={k: rng.uniform(0, 10, (2, 2)) for k in ("desk", "kitchen", "door", "printer")},
                        clutter=rng.uniform(0, 10, (3, 2)), n_people=1, positions=rng.uniform(0, 10, (1, 9, 2)),
                        robot_pose=rng.uniform(0, 10, (9, 3)))
plot_scene(out / "people" / "office_scene.png", scene, {"leg_detector": [SimpleNamespace(positions=np.ones((2, 2)))]},
           SimpleNamespace(track_history={0: rng.uniform(0, 10, (5, 3))}), "scene")

from hriml.sim.perception_replay import _figures
stats = pd.DataFrame({"stage": ["cnn (x)", "tracking", "end-to-end (frame -> command)"], "mean_ms": [8.0, 1.0, 20.0],
                      "p95_ms": [9.0, 1.5, 25.0]})
class Res:
    operators, joints_2d, action_names, ids = [True], rng.uniform(20, 100, (1, 15, 2)), ["walk"], [1]
    def __len__(self):
        return 1
keep = [{"registration": r, "depth": rng.uniform(0.5, 6, (60, 80)), "result": Res(), "t": 1.0} for r in (True, False)]
_figures(out / "perception", stats, SimpleNamespace(keep=keep), oracle=False)

from hriml.qsr.hmm import QTCHMM
from hriml.qsr.hmm_draw import draw_hmm
draw_hmm(QTCHMM(), out / "hmm.png")

light = "matplotlib.pyplot" in sys.modules  # before Lightning's torchmetrics imports it (on import)

from hriml.apps.table1 import plot as table1_plot
raw = pd.DataFrame([{"model": m, "seed": s, **{f"mpjpe_mm_{ms}": 50.0 + s for ms in (330, 720, 1000)}}
                    for m in ("seq2seq_base", "zero_velocity") for s in range(2)])
(out / "table1").mkdir()
table1_plot(raw, out / "table1" / "table1.png")

from hriml.bench.forecast import plot as latency_plot
latency_plot(pd.DataFrame([{"model": m, "horizon_ms": 1000, "torch_t1_p50_ms": 2.0, "ort_t1_p50_ms": 0.4}
                           for m in "ab"]), out / "bench" / "latency.png")

from hriml.data.pose3d_frames import SceneFrames
from hriml.models.pose3d import Pose3DNet
from hriml.training.pose3d_module import _plot, evaluate_pose3d, summarise
torch.manual_seed(0)
frames = SceneFrames(1, frames_per_scene=1, split="test", people=(1,))
net = Pose3DNet(width=0.5, head_channels=16, stages=1, res_blocks=1).eval()
records, _ = evaluate_pose3d(net, frames)
_plot(summarise(records), records, frames, net, out / "pose3d")

import matplotlib
plt = sys.modules.get("matplotlib.pyplot")
figures = plt.get_fignums() if plt else []
print(json.dumps({"pyplot": light, "backend": matplotlib.get_backend(), "pyplot_figures": figures}))
'''


@pytest.mark.slow  # draws every figure in a subprocess (~20 s); the static scan below runs by default
def test_drawing_every_figure_leaves_the_users_backend_and_never_imports_pyplot(tmp_path):
    env = dict(os.environ, MPLBACKEND="template", OMP_NUM_THREADS="1")
    p = subprocess.run([sys.executable, "-c", DRAW_EVERYTHING, str(tmp_path)], env=env, capture_output=True,
                       text=True, timeout=600)
    assert p.returncode == 0, p.stderr[-3000:]
    state = json.loads(p.stdout.strip().splitlines()[-1])
    # no pyplot before the modules that pull in Lightning (its torchmetrics imports pyplot), no pyplot figure after
    assert state == {"pyplot": False, "backend": "template", "pyplot_figures": []}
    drawn = sorted(str(f.relative_to(tmp_path)) for f in tmp_path.rglob("*.*"))
    assert drawn == ["bench/latency.png", "eval/error_vs_horizon.png", "eval/wrist_trajectories.png", "hmm.png",
                     "passby/decision_lead.png", "people/office_scene.png", "perception/figures/frame.png",
                     "perception/figures/latency.png", "pose3d/example_frame.png", "pose3d/mpjpe_by_occlusion.png",
                     "report/fig5.png", "report/reactions.png", "table1/table1.png", "w.gif"]


def test_no_module_imports_pyplot_or_switches_the_backend():
    found = []
    for path in sorted(SRC.rglob("*.py")):
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            names = []
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.module:
                names = [node.module] + [f"{node.module}.{a.name}" for a in node.names]
            elif isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute) and node.func.attr == "use":
                if isinstance(node.func.value, ast.Name) and node.func.value.id in ("matplotlib", "mpl"):
                    found.append(f"{path.relative_to(SRC)}:{node.lineno} calls matplotlib.use")
            found += [f"{path.relative_to(SRC)}:{node.lineno} imports {n}" for n in names
                      if n == "matplotlib.pyplot" or n.startswith("matplotlib.pyplot.") or n == "pylab"]
    assert not found, "\n".join(found)


def test_save_figure_is_atomic_and_takes_the_format_from_the_suffix(tmp_path):
    fig = new_figure((2, 1))
    fig.subplots().plot([0, 1], [1, 0])
    assert save_figure(fig, tmp_path / "sub" / "f.svg").read_text().lstrip().startswith("<?xml")
    assert save_figure(fig, tmp_path / "f.png", dpi=50).read_bytes()[:4] == b"\x89PNG"
    with pytest.raises(ValueError):
        save_figure(fig, tmp_path / "g.nope")  # an unknown format: nothing written, no temporary file left
    assert sorted(p.name for p in tmp_path.iterdir()) == ["f.png", "sub"]
