"""``hriml-replay scenario=multihuman_perception``: the whole perception chain of the MHRI seed (002 §3.3-3.5:
CNN, Algorithm 1, Eq. 8 actions, Algorithm 2 tracker) on rendered frames inside a multi-human task (§5.6),
with the time of every stage per frame and the end-to-end latency from frame to robot command.

**The rendered task.** The people of :mod:`hriml.sim.multihuman` live in ``robot_base`` (z up, the robot on
a 0.8 m table, people across it along +x facing the robot). :data:`SCENE_FROM_BASE` maps ``robot_base`` to the
world frame :func:`hriml.data.scenes.render` needs (z up, floor at z = 0, the camera looking toward +y at a
back wall): a rotation of +90 degrees about z (robot_base +x -> world +y) and the floor lift ``BASE_HEIGHT``.
The camera (:func:`multihuman_camera`; 455 x 256, 90 degrees horizontal field of view, as the CNN's training
scenes) stands behind the robot, 1.3 m above the floor, looking across the table at the people (2.5-3 m
away, inside the training scenes' 2-6 m); the back wall is ``WALL_BASE_X`` = 4 m out along robot_base +x.
Poses are converted ``INHARD17`` -> ``PANOPTIC15`` (:func:`hriml.skeleton.convert_layout`). Only the people
are rendered: the robot and the table do not occlude them (an open item).

**The hook.** :class:`ChainPerception` is ``run_task``'s perception hook: each tick it renders the true poses,
runs :class:`hriml.perception.chain.PerceptionChain` on (depth, thermal), maps the people back to
``robot_base`` and hands them (and the chain's operators) to the robot. It also scores the chain against the
truth: perceived people are matched to the true ones (Hungarian assignment, scipy, on the mean 3D joint
distance; a pair farther than ``match_m`` apart is no match). The perceived frame is used in the same
simulated tick: the measured latency is reported, not injected into the simulation (an open item).

**The replay.** :func:`perception_replay` runs the task per seed twice: with the default noisy-truth
perception (``run_task``'s truth + Gaussian noise: the reference) and with the chain, then writes
``results.{csv,md}`` (task metrics side by side; perception quality: MPJPE of the matched people, people
found, false people, id switches, operator identification), ``timing.{csv,md}`` (per stage and frame: mean,
median, p95, max ms of render, cnn, association, action, tracker, the chain's total, control, and the
end-to-end latency; the real-time factor of each run), ``ticks.csv``, ``config.yaml``, ``summary.json``,
``figures/latency.png`` (stacked mean time per stage, p95 latency marked) and ``figures/frame.png`` (a
rendered frame with the chain's skeletons, ids and actions), and an MLflow run of ``hriml-replay``.

Hand-written: the scene placement, the bookkeeping and the tables; the parts are the modules named above.
"""

from __future__ import annotations

import json
import logging
import math
import os
import time
from pathlib import Path

import numpy as np
import pandas as pd

from hriml.data.scenes import Scene, SceneCamera, render
from hriml.files import atomic_write_text
from hriml.machine import cpu_model
from hriml.perception.chain import PerceptionChain
from hriml.perception.skeleton_tracker import SkeletonTracker, mean_joint_distances
from hriml.sensing.frames import RigidTransform
from hriml.sensing.pinhole import Intrinsics
from hriml.sim.multihuman import BASE_HEIGHT, TASKS, Percept, run_task
from hriml.skeleton import convert_layout
from hriml.tables import new_figure, save_figure, write_table

__all__ = ["SCENE_FROM_BASE", "WALL_BASE_X", "multihuman_camera", "render_people", "ChainPerception",
           "build_chain", "perception_replay", "SCENARIO_KEYS", "TASK_OPERATORS"]

log = logging.getLogger("hriml.replay")

#: robot_base -> the scene's world frame (rotation +90 deg about z: base +x -> world +y; floor at world z = 0)
SCENE_FROM_BASE = RigidTransform(np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]]),
                                 np.array([0.0, 0.0, BASE_HEIGHT]), "robot_base", "world")
#: the back wall, robot_base x (m)
WALL_BASE_X = 4.0
CAMERA_EYE = (-1.5, 0.0, 0.5)  # robot_base: 1.5 m behind the robot, 1.3 m above the floor
CAMERA_TARGET = (1.2, 0.0, 0.1)  # the people's chests across the table
_OPERATORS = {"safety_static": 0, "safety_dynamic": 0, "safety_step_in": 0, "safety_crossing": 0, "autonomous": 0,
              "operator_nonoperator": 1, "multi_operator": 2}
TASK_OPERATORS = _OPERATORS  #: the scripted operators of each task (the chain's preset operator count)
_NECK = 0  # PANOPTIC15's root joint (Algorithm 1)
_STAGES = ("render", "cnn", "association", "action", "tracker", "total", "control_ms", "latency_ms")


def multihuman_camera(eye=CAMERA_EYE, target=CAMERA_TARGET, image_size=(455, 256), hfov_deg: float = 90.0):
    """A :class:`~hriml.data.scenes.SceneCamera` at ``eye`` looking at ``target`` (both ``robot_base``)."""
    w, h = (int(v) for v in image_size)
    eye_w, tgt_w = SCENE_FROM_BASE.apply(np.asarray(eye, float)), SCENE_FROM_BASE.apply(np.asarray(target, float))
    return SceneCamera(Intrinsics.from_fov(w, h, float(hfov_deg)), RigidTransform.look_at(eye_w, tgt_w))


def render_people(poses_base, camera, seed: int = 0, noise: bool = True) -> dict:
    """Render people ``(P, 17, 3)`` (``INHARD17``, ``robot_base``) or ``(P, 15, 3)`` (``PANOPTIC15``) as the
    camera sees them: :func:`hriml.data.scenes.render`'s dict (``joints_3d`` camera frame) plus ``poses_world``."""
    P = np.asarray(poses_base, dtype=np.float64)
    if P.ndim != 3 or P.shape[1:] not in ((17, 3), (15, 3)):
        raise ValueError(f"render_people: poses_base must be (P, 17, 3) INHARD17 or (P, 15, 3) PANOPTIC15, got "
                         f"{P.shape}")
    p15 = convert_layout(P, "INHARD17", "PANOPTIC15") if P.shape[1] == 17 else P
    world = SCENE_FROM_BASE.apply(p15)
    scene = Scene(world[None], camera, seed=int(seed), wall_y=float(SCENE_FROM_BASE.apply([WALL_BASE_X, 0, 0])[1]))
    r = render(scene, 0, noise=noise)
    r["poses_world"] = world
    return r


def _match(true: np.ndarray, pred: np.ndarray, match_m: float) -> list[tuple[int, int, float]]:
    """Hungarian pairs ``(true i, pred k, mean joint distance m)`` with distance < ``match_m``."""
    from scipy.optimize import linear_sum_assignment  # scipy.optimize: only the quality scoring needs it

    if not len(true) or not len(pred):
        return []
    C = mean_joint_distances(true, pred, np.isfinite(true).all(-1), np.isfinite(pred).all(-1))
    C = np.where(np.isfinite(C), C, 1e6)
    rows, cols = linear_sum_assignment(C)
    return [(int(i), int(k), float(C[i, k])) for i, k in zip(rows, cols) if C[i, k] < match_m]


class ChainPerception:
    """``run_task``'s perception hook (see the module docstring): render -> chain -> ``robot_base``.

    ``rows``: one dict per (tick, true person) (``t``, ``registration``, ``person``, ``role``, ``in_view`` =
    neck visible, ``matched``, ``id``, ``mpjpe_mm``, ``operator``); ``frames``: per tick the number of
    perceived people and of false ones; ``keep``: rendered frames kept for the figure.
    """

    def __init__(self, chain, camera=None, seed: int = 0, match_m: float = 0.5, keep_every: int = 25):
        self.chain = chain
        self.camera = camera if camera is not None else multihuman_camera()
        self.base_from_cam = SCENE_FROM_BASE.inverse() @ self.camera.camera_to_world
        self.seed, self.match_m, self.keep_every = int(seed), float(match_m), int(keep_every)
        self.roles: list[str] = []
        self.rows: list[dict] = []
        self.frames: list[dict] = []
        self.keep: list[dict] = []
        self.n = 0

    def start(self, task: str, roles: list[str]) -> None:
        self.chain.reset()
        self.roles = list(roles)
        self.rows, self.frames, self.keep, self.n = [], [], [], 0

    def __call__(self, t: float, truth) -> Percept:
        t0 = time.perf_counter()
        r = render_people(truth, self.camera, seed=self.seed * 1_000_003 + self.n)
        render_ms = 1e3 * (time.perf_counter() - t0)
        image = np.stack([r["depth"], r["thermal"]]).astype(np.float32)
        res = self.chain.step(image, self.camera.intrinsics.K, truth=r)
        joints = self.base_from_cam.apply(res.joints_3d) if len(res) else np.zeros((0, 15, 3))
        true15 = convert_layout(np.asarray(truth, dtype=np.float64), "INHARD17", "PANOPTIC15")
        pairs = {i: (k, d) for i, k, d in _match(true15, joints, self.match_m)}
        reg = t < 0
        for i in range(len(true15)):
            k = pairs.get(i, (None, None))[0]
            row = {"t": t, "registration": reg, "person": i, "role": self.roles[i] if i < len(self.roles) else "",
                   "in_view": bool(r["visible"][i, _NECK]), "matched": k is not None}
            if k is not None:
                row.update(id=int(res.ids[k]), operator=bool(res.operators[k]), action=int(res.actions[k]),
                           mpjpe_mm=1e3 * float(np.nanmean(np.linalg.norm(joints[k] - true15[i], axis=-1))))
            self.rows.append(row)
        self.frames.append({"t": t, "registration": reg, "perceived": len(res), "false_people": len(res) - len(pairs)})
        if self.n % self.keep_every == 0 or (reg and not any(f["registration"] for f in self.keep)):
            self.keep.append({"t": t, "registration": reg, "depth": r["depth"], "result": res})
        self.n += 1
        return Percept(joints, res.operators, {"render": render_ms, **res.timings}, ids=np.asarray(res.ids), stamp=t)


# ------------------------------------------------------------------------------------------ building
SCENARIO_KEYS = {"kind", "name", "task", "seeds", "n_trajectories", "n_blocks", "max_time_s", "perception_hz",
                 "perception_noise_m", "pose3d_model", "action_model", "maps", "operators", "threads",
                 "registration_s", "camera", "tracker", "association", "match_m"}


def _load_cnn(path):
    if path is None:
        return None
    p = Path(str(path))
    if p.suffix == ".ckpt":
        from hriml.training.pose3d_module import load_pose3d_net  # lightning + torch: only for a .ckpt model

        return load_pose3d_net(p)
    if p.suffix != ".onnx":
        raise ValueError(f"scenario.pose3d_model={p}: expected an .onnx file (hriml-export) or a .ckpt (hriml-train "
                         "task=pose3d)")
    if not p.is_file():
        raise FileNotFoundError(f"scenario.pose3d_model={p}: no such file")
    return p


def build_chain(scn: dict, n_operators: int):
    """A :class:`PerceptionChain` from the scenario config (``pose3d_model``, ``action_model``, ``maps``, ...)."""
    maps = scn.get("maps", "cnn")
    if maps not in ("cnn", "ground_truth"):
        raise ValueError(f"scenario.maps: expected cnn or ground_truth, got {maps!r}")
    if maps == "cnn" and not scn.get("pose3d_model"):
        raise ValueError("scenario.pose3d_model is null but scenario.maps=cnn: pass scenario.pose3d_model=<.onnx from "
                         "hriml-export or .ckpt from hriml-train task=pose3d>, or scenario.maps=ground_truth (the "
                         "oracle: maps encoded from the rendered truth)")
    cnn = _load_cnn(scn.get("pose3d_model")) if maps == "cnn" else None
    tracker = SkeletonTracker(**(scn.get("tracker") or {}))
    return PerceptionChain(cnn, scn.get("action_model"), tracker, maps=maps, n_operators=n_operators,
                           threads=scn.get("threads") or 1, **(scn.get("association") or {}))


# ------------------------------------------------------------------------------------------ tables
def _quality(hook: ChainPerception, n_ops: int, operator_ids: set) -> dict:
    rows = pd.DataFrame(hook.rows)
    task = rows[~rows["registration"]] if len(rows) else rows
    out = {"mpjpe_mm": float("nan"), "found_pct": float("nan"), "found_in_view_pct": float("nan"),
           "false_people_per_frame": float("nan"), "id_switches": 0, "operator_id_correct_pct": float("nan"),
           "operators_identified": len(operator_ids), "operators_expected": n_ops}
    if not len(task):
        return out
    m = task[task["matched"]]
    out["mpjpe_mm"] = float(m["mpjpe_mm"].mean()) if len(m) else float("nan")
    out["found_pct"] = 100.0 * float(task["matched"].mean())
    iv = task[task["in_view"]]
    out["found_in_view_pct"] = 100.0 * float(iv["matched"].mean()) if len(iv) else float("nan")
    fr = [f["false_people"] for f in hook.frames if not f["registration"]]
    out["false_people_per_frame"] = float(np.mean(fr)) if fr else float("nan")
    switches, correct = 0, []
    for _, g in rows.groupby("person"):
        ids = g.loc[g["matched"], "id"].astype(int).tolist() if "id" in g else []
        switches += sum(a != b for a, b in zip(ids, ids[1:]))
        main = pd.Series(ids).mode().iloc[0] if ids else None  # the id this person mostly had
        is_op = main is not None and int(main) in operator_ids
        correct.append(is_op == (g["role"].iloc[0] == "operator"))
    out["id_switches"] = int(switches)
    out["operator_id_correct_pct"] = 100.0 * float(np.mean(correct))
    return out


def _stats(ticks: pd.DataFrame) -> pd.DataFrame:
    names = {"render": "render (simulated sensor; not in the latency)", "cnn": "cnn", "association": "association",
             "action": "action", "tracker": "tracker (+ operators)", "total": "chain total (frame -> people)",
             "control_ms": "control (potential field + IK + MPC)", "latency_ms": "end-to-end (frame -> command)"}
    rows = []
    for k in _STAGES:
        if k not in ticks:
            continue
        v = ticks[k].dropna().to_numpy(dtype=float)
        if not len(v):
            continue
        rows.append({"stage": names[k], "mean_ms": v.mean(), "median_ms": float(np.median(v)),
                     "p95_ms": float(np.percentile(v, 95)), "max_ms": v.max(), "n_frames": len(v)})
    return pd.DataFrame(rows)


_SEPARATION_KEYS = ("sep_min_m", "contacts", "psd_measured_s", "v_near_max_mps")
_TASK_KEYS = {"safety": ("safety_rate", "trajectories", "contacts_5cm", "timeouts", "closest_m", *_SEPARATION_KEYS),
              "collab": ("effectiveness", "efficiency_s", "h_idle", "r_idle", "c_act", "i_del", *_SEPARATION_KEYS)}


def _figures(out: Path, stats: pd.DataFrame, hook: ChainPerception, oracle: bool) -> list[Path]:
    from hriml.models.pose3d import limbs_of  # the CNN's module brings torch: figures only

    figs = []
    s = stats.set_index("stage")["mean_ms"]
    parts = [(n, v) for n, v in s.items() if not n.startswith(("chain total", "end-to-end", "render"))]
    fig = new_figure((6.5, 3.2))
    ax = fig.subplots()
    left = 0.0
    for n, v in parts:
        name = "maps from the truth (oracle)" if oracle and n == "cnn" else n.split(" (")[0]
        ax.barh([0], [v], left=left, label=f"{name} {v:.2f} ms")
        left += v
    p95 = stats.set_index("stage")["p95_ms"].get("end-to-end (frame -> command)")
    if p95 is not None:
        ax.axvline(p95, color="k", ls="--", lw=1, label=f"end-to-end p95 {p95:.1f} ms")
    ax.set_yticks([])
    ax.set_xlabel("ms per frame (mean)")
    ax.set_title("Perception chain + control, per frame")
    ax.legend(fontsize=7, loc="center left", bbox_to_anchor=(1.0, 0.5))
    figs.append(save_figure(fig, out / "figures" / "latency.png", dpi=110, bbox_inches="tight"))
    if hook.keep:
        reg = [f for f in hook.keep if f["registration"]]
        task = [f for f in hook.keep if not f["registration"]]
        shown = reg[:1] + task[len(task) // 2:len(task) // 2 + 1]
        fig = new_figure((5.2 * len(shown), 3.2))
        axes = fig.subplots(1, len(shown), squeeze=False)
        for ax, f in zip(axes[0], shown):
            ax.imshow(f["depth"], cmap="gray_r", vmin=0.5, vmax=6.0)
            res = f["result"]
            for k in range(len(res)):
                c = "tab:red" if res.operators[k] else "tab:green"
                j2 = res.joints_2d[k]
                for a, b in limbs_of():
                    if np.isfinite(j2[[a, b]]).all():
                        ax.plot(j2[[a, b], 0], j2[[a, b], 1], color=c, lw=1.5)
                lab = res.action_names[k] or "?"
                nk = j2[_NECK] if np.isfinite(j2[_NECK]).all() else np.nanmean(j2, axis=0)
                ax.text(nk[0], nk[1] - 12, f"id {res.ids[k]} {lab}", color=c, fontsize=7, ha="center")
            ax.set_title(f"t = {f['t']:.1f} s" + (" (registration)" if f["registration"] else ""), fontsize=8)
            ax.axis("off")
        figs.append(save_figure(fig, out / "figures" / "frame.png", dpi=110, bbox_inches="tight"))
    return figs


# ------------------------------------------------------------------------------------------ the replay
def perception_replay(cfg) -> dict:
    """The ``multihuman_perception`` scenario of ``hriml-replay`` (see the module docstring)."""
    scn, task, n_ops = _scenario(cfg)
    threads = int(scn.get("threads") or cfg.get("threads") or 1)
    import torch  # the CNN's and the chain's threads: torch is loaded for the run, not for the module

    torch.set_num_threads(threads)
    chain = build_chain(scn, n_ops)  # errors (no model, bad path) before any work
    camera = _camera(scn)
    out = _out_dir(cfg)
    kw = _task_kwargs(scn)
    t_start = time.perf_counter()
    label = f"chain ({scn.get('maps', 'cnn')})"
    runs, ticks, hooks = _run_seeds(task, scn, chain, camera, kw, n_ops, label)
    table = _results_table(runs, task)
    atomic_write_text(out / "ticks.csv", ticks.to_csv(index=False))
    stats = _stats(ticks[~ticks["registration"]] if len(ticks) else ticks)
    write_table(table, out, "results", f"Multi-human task {task}: noisy truth vs the perception chain",
                _results_notes(scn, task, n_ops, kw, label))
    write_table(stats, out, "timing", f"Per-frame time of each stage: {task}, {label}",
                _timing_notes(scn, table, kw, label, threads))
    figures = []
    if cfg.get("figures", True) and len(stats):
        figures = _figures(out, stats, hooks[-1], scn.get("maps") == "ground_truth")
    seconds = time.perf_counter() - t_start
    summary = _summary(scn, task, n_ops, seconds, out, table, stats, figures)
    atomic_write_text(out / "summary.json", json.dumps(summary, indent=2, default=float))
    if cfg.get("mlflow"):
        summary["mlflow_run_id"] = _log_mlflow(scn, table, stats, out)
        atomic_write_text(out / "summary.json", json.dumps(summary, indent=2, default=float))
    log.info("%s\n\n%s", (out / "results.md").read_text(), (out / "timing.md").read_text())
    log.info("results in %s (%.1f s)", out, seconds)
    return summary


def _scenario(cfg) -> tuple[dict, str, int]:
    """The scenario config as a dict, checked (no unknown key, a known task, an action model when the task has
    operators); ``(scenario, task, operators)``."""
    from omegaconf import OmegaConf  # hydra's config library: only a replay run has a config

    scn = OmegaConf.to_container(cfg.scenario, resolve=True)
    unknown = sorted(set(scn) - SCENARIO_KEYS)
    if unknown:
        raise ValueError(f"scenario (multihuman_perception): unknown keys {unknown}; expected some of "
                         f"{sorted(SCENARIO_KEYS)}")
    task = scn.get("task", "safety_dynamic")
    if task not in TASKS:
        raise ValueError(f"scenario.task: expected one of {list(TASKS)}, got {task!r}")
    n_ops = _OPERATORS[task] if scn.get("operators") is None else int(scn["operators"])
    if n_ops and not scn.get("action_model"):
        raise ValueError(f"scenario.task={task} has {n_ops} operator(s), identified by T-pose (seed §3.4): pass "
                         "scenario.action_model=<action_classifier.pt of train_action> (or scenario.operators=0: "
                         "every perceived person is then an obstacle)")
    return scn, task, n_ops


def _camera(scn: dict):
    """The scenario's camera (``scenario.camera``; defaults: :func:`multihuman_camera`'s)."""
    cam = scn.get("camera") or {}
    return multihuman_camera(cam.get("eye", CAMERA_EYE), cam.get("target", CAMERA_TARGET),
                             cam.get("image_size", (455, 256)), cam.get("hfov_deg", 90.0))


def _out_dir(cfg) -> Path:
    """The run folder (``out_dir``, else Hydra's output folder), created, with the resolved ``config.yaml``."""
    from hydra.core.hydra_config import HydraConfig  # hydra: only a replay run has a run folder
    from omegaconf import OmegaConf  # hydra's config library: only a replay run has a config

    out = Path(cfg.out_dir) if cfg.get("out_dir") else Path(HydraConfig.get().runtime.output_dir)
    out.mkdir(parents=True, exist_ok=True)
    atomic_write_text(out / "config.yaml", OmegaConf.to_yaml(cfg, resolve=True))
    return out


def _task_kwargs(scn: dict) -> dict:
    """``run_task``'s keyword arguments common to both runs of a seed."""
    return {"n_trajectories": int(scn.get("n_trajectories", 6)), "n_blocks": int(scn.get("n_blocks", 2)),
            "max_time_s": float(scn.get("max_time_s", 120.0)), "perception_hz": float(scn.get("perception_hz", 10.0)),
            "perception_noise_m": float(scn.get("perception_noise_m", 0.02))}


def _run_seeds(task: str, scn: dict, chain, camera, kw: dict, n_ops: int,
               label: str) -> tuple[pd.DataFrame, pd.DataFrame, list[ChainPerception]]:
    """Per seed, the task with the noisy-truth reference and with the chain; ``(one row of metrics per run, the
    chain's ticks of every seed, the hooks)``."""
    results, all_ticks, hooks = [], [], []
    for seed in [int(s) for s in scn.get("seeds", [0])]:
        ref = run_task(task, seed=seed, **kw)
        results.append({"perception": "noisy truth (reference)", "seed": seed, **ref.metrics, "seconds": ref.seconds,
                        "real_time_factor": ref.metrics["duration_s"] / ref.seconds})
        log.info("%s seed %d, noisy truth: %s (%.1f s)", task, seed, ref.metrics, ref.seconds)
        hook = ChainPerception(chain, camera, seed=seed, match_m=float(scn.get("match_m", 0.5)))
        res = run_task(task, seed=seed, perception=hook, registration_s=float(scn.get("registration_s", 2.0)), **kw)
        q = _quality(hook, n_ops, set(chain.operator_ids))
        results.append({"perception": label, "seed": seed, **res.metrics, **q, "seconds": res.seconds,
                        "real_time_factor": res.metrics["duration_s"] / res.seconds})
        log.info("%s seed %d, %s: %s %s (%.1f s)", task, seed, label, res.metrics, q, res.seconds)
        all_ticks.append(pd.DataFrame(res.ticks).assign(seed=seed))
        hooks.append(hook)
    ticks = pd.concat(all_ticks, ignore_index=True) if all_ticks else pd.DataFrame()
    return pd.DataFrame(results), ticks, hooks


def _results_table(df: pd.DataFrame, task: str) -> pd.DataFrame:
    """One row per perception: the task's metrics and the perception quality, mean over the seeds (counts summed,
    the closest distance the minimum)."""
    keys = _TASK_KEYS["safety" if task.startswith("safety") else "collab"]
    qkeys = ("mpjpe_mm", "found_pct", "found_in_view_pct", "false_people_per_frame", "id_switches",
             "operators_identified", "operators_expected", "operator_id_correct_pct")
    cols = [c for c in ("perception", *keys, *qkeys, "duration_s", "solve_ms_mean", "seconds", "real_time_factor")
            if c in df]
    num = [c for c in cols if c != "perception"]
    table = df[cols].groupby("perception", sort=False)[num].mean().reset_index()
    table.insert(1, "seeds", len(df) // 2)
    for c in ("trajectories", "contacts_5cm", "contacts", "timeouts", "id_switches"):
        if c in df:
            table[c] = df.groupby("perception", sort=False)[c].sum(min_count=1).to_numpy()
    for c in ("closest_m", "sep_min_m"):
        if c in df:
            table[c] = df.groupby("perception", sort=False)[c].min().to_numpy()
    return table


def _results_notes(scn: dict, task: str, n_ops: int, kw: dict, label: str) -> list[str]:
    """The notes under ``results.md``: the two perceptions compared and how quality is scored."""
    sigma = kw["perception_noise_m"]
    notes = [f"task {task}, seeds {list(scn.get('seeds', [0]))}; both runs per seed draw the same random numbers for "
             "the people's scripts (they diverge once the robot behaves differently)",
             f"reference: run_task's default perception, every true joint + N(0, {sigma:g} m) at "
             f"{kw['perception_hz']:g} Hz (expected MPJPE {1e3 * sigma * 2 * math.sqrt(2 / math.pi):.1f} mm); its "
             "quality columns are empty",
             f"chain: render (455x256 depth + thermal, camera behind the robot) -> {label} -> Algorithm 1 -> "
             f"actions ({'classifier ' + str(scn['action_model']) if scn.get('action_model') else 'none'}) -> "
             "Algorithm 2 tracker -> operators by T-pose; obstacles = perceived people not identified as operators",
             f"quality (task ticks, registration excluded): a perceived person matches a true one by Hungarian "
             f"assignment on the mean 3D joint distance below {scn.get('match_m', 0.5)} m; mpjpe_mm over the 15 "
             "PANOPTIC15 joints of matched people; found_pct = matched person-frames / true person-frames "
             "(found_in_view_pct: those whose neck is visible); id_switches = changes of a true person's "
             "tracker id; operator_id_correct_pct = people whose identified role (their most frequent id is an "
             "operator's) equals the scripted role",
             "maps=ground_truth is an oracle (maps encoded from the rendered truth): it isolates the CNN's share"]
    if n_ops:
        notes.append(f"registration: {scn.get('registration_s', 2.0)} s before the task, the operators in T-pose")
    return notes


def _timing_notes(scn: dict, table: pd.DataFrame, kw: dict, label: str, threads: int) -> list[str]:
    """The notes under ``timing.md``: the machine, what the latency spans, the real-time factors."""
    rtf = {r["perception"]: r["real_time_factor"] for r in table.to_dict("records")}
    tnotes = [f"per task frame (perception tick at {kw['perception_hz']:g} Hz), {label}; ms wall clock on "
              f"{cpu_model()} ({os.cpu_count()} logical CPUs), {threads} thread(s) for ONNX Runtime / torch",
              "end-to-end latency = chain total (frame -> people, operators) + the robot's control step on that "
              "tick (potential field + IK + MPC), from frame to robot command; rendering is the simulated sensor",
              "real-time factor (simulated s / wall s of the whole trial): " +
              ", ".join(f"{k} {v:.2f}" for k, v in rtf.items()),
              "seed Table IV (GPU): estimation 27-28 ms, recognition 0.5-3.3 ms, tracking 2.9-3.6 ms"]
    if scn.get("maps") == "ground_truth":
        tnotes.append("maps=ground_truth: 'cnn' is the time to encode the truth's maps, not a network's")
    return tnotes


def _summary(scn: dict, task: str, n_ops: int, seconds: float, out: Path, table: pd.DataFrame, stats: pd.DataFrame,
             figures: list[Path]) -> dict:
    """``summary.json``: the scenario, the results table, the end-to-end latency and the figures."""
    lat = stats.set_index("stage") if len(stats) else None
    return {"scenario": scn.get("name", "multihuman_perception"), "task": task, "maps": scn.get("maps", "cnn"),
            "pose3d_model": scn.get("pose3d_model"), "action_model": scn.get("action_model"),
            "seeds": list(scn.get("seeds", [0])), "operators": n_ops, "seconds": seconds, "out": str(out),
            "results": table.to_dict("records"),
            "latency_ms": None if lat is None else {k: float(lat.loc["end-to-end (frame -> command)", k])
                                                    for k in ("mean_ms", "median_ms", "p95_ms")},
            "figures": [str(f) for f in figures]}


def _key(s: str) -> str:
    return "".join(c if c.isalnum() else "_" for c in s).strip("_")


def _log_mlflow(scn: dict, table: pd.DataFrame, stats: pd.DataFrame, out: Path) -> str | None:
    """One run of experiment ``hriml-replay``: parameters, the results' numbers per perception, the stages'
    mean / p95 ms, the run folder's files."""
    from hriml.training.tracking import log_replay_run  # hydra + the MLflow client: only a logged run needs them

    params = {k: scn.get(k) for k in ("task", "maps", "pose3d_model", "action_model", "operators", "seeds",
                                      "perception_hz")}
    metrics = {}
    for r in table.to_dict("records"):
        who = "reference" if r["perception"].startswith("noisy") else "chain"
        metrics.update({f"{who}/{k}": v for k, v in r.items() if isinstance(v, (int, float, np.integer, np.floating))})
    for r in stats.to_dict("records"):
        name = _key(r["stage"].split(" (")[0])
        metrics[f"timing/{name}_mean_ms"], metrics[f"timing/{name}_p95_ms"] = r["mean_ms"], r["p95_ms"]
    return log_replay_run(f"{scn.get('name', 'multihuman_perception')}_{out.name}", params, metrics, out)
