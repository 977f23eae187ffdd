"""Training and evaluating the multi-person 3D pose CNN (seed 002 §3.3, §5.1): ``hriml-train task=pose3d``.

- The data: :class:`~hriml.data.pose3d_frames.SceneFrames` / :class:`~hriml.data.pose3d_frames.Pose3DDataModule`
  (rendered synthetic scenes, 1-4 people each, split by scene seed).
- :class:`Pose3DModule`: :class:`~hriml.models.pose3d.Pose3DNet` under the loss of Eq. 6
  (:func:`~hriml.models.pose3d.pose3d_loss`, weights ``w_2d``, ``w_loc``, ``w_sup``), Adam with cosine decay.
  Validation: the loss, and the MPJPE of Algorithm 1 on the network's maps (``val/mpjpe_mm``), which picks
  the best checkpoint.
- :func:`evaluate_pose3d`: every test frame through the network and the association, in both orders
  (``depth``: the seed's priority; ``paf``: OpenPose's), predicted people matched to the true ones
  (Hungarian, on the mean pixel distance of their joints; a pair further than ``match_px`` apart is no
  match). Per true person: matched or not, MPJPE (mm, camera frame, all 15 joints, visible or not),
  root-relative MPJPE (neck aligned), and the MPJPE of its visible and of its hidden joints.
- :func:`report_pose3d`: the tables and figures of a ``hriml-train task=pose3d`` run
  (:class:`hriml.training.tasks.Pose3DTask`; re-run on a finished run with ``hriml-bench pose3d-reevaluate <run>``);
  :func:`load_pose3d_net` rebuilds the network from a checkpoint (``torch.load(weights_only=True)``).

Hand-written: the evaluation protocol (matching, occlusion split) is this project's;
the assignment is scipy's ``linear_sum_assignment``.
"""

from __future__ import annotations

import json
import logging
import time
from pathlib import Path

import lightning as L
import numpy as np
import pandas as pd
import torch
from scipy.optimize import linear_sum_assignment

from hriml import kinds
from hriml.data.pose3d_frames import SceneFrames
from hriml.data.scenes import OCCLUSION_BINS, occlusion_level
from hriml.files import atomic_write_text
from hriml.models.pose3d import Pose3DNet, limbs_of, pose3d_loss
from hriml.perception.pose3d_inference import associate
from hriml.perception.skeleton_tracker import mean_joint_distances
from hriml.tables import new_figure, save_figure, write_table
from hriml.training.checkpoint import load_checkpoint
from hriml.training.metrics import check_loss

__all__ = ["MODEL_KIND", "Pose3DModule", "evaluate_pose3d", "match_people", "summarise", "order_comparison",
           "report_pose3d", "load_pose3d_net", "occlusion_bin"]

log = logging.getLogger("hriml.train")

MODEL_KIND = kinds.POSE3D


def occlusion_bin(level: float) -> str:
    """The :data:`~hriml.data.scenes.OCCLUSION_BINS` name of an occlusion level (share of hidden joints)."""
    for name, (lo, hi) in OCCLUSION_BINS.items():
        if lo < level <= hi:
            return name
    return "none"


class Pose3DModule(L.LightningModule):
    """:class:`Pose3DNet` trained with Eq. 6; ``val/mpjpe_mm`` = MPJPE of Algorithm 1 on the val frames."""

    def __init__(self, net: dict | None = None, w_2d: float = 1.0, w_loc: float = 1.0, w_sup: float = 0.1,
                 lr: float = 1e-3, weight_decay: float = 0.0, scheduler: str = "cosine",
                 K: list | None = None, kind: str = MODEL_KIND):
        super().__init__()
        if kind != MODEL_KIND:
            raise ValueError(f"Pose3DModule: kind must be {MODEL_KIND!r}, got {kind!r}")
        if scheduler not in ("cosine", "none"):
            raise ValueError(f"optim.scheduler must be cosine or none, got {scheduler!r}")
        self.save_hyperparameters()
        self.net = Pose3DNet(**(net or {}))
        self._val: list = []

    def forward(self, image):
        return self.net(image)

    def training_step(self, batch, batch_idx):
        image, target = batch
        loss = pose3d_loss(self.net(image), target, self.hparams.w_2d, self.hparams.w_loc, self.hparams.w_sup,
                           loc_mask=target["loc_mask"])
        check_loss(loss["total"], self.global_step, self.hparams.lr)
        for k in ("l2d", "loc", "sup"):
            self.log(f"train/{k}", loss[k], on_step=True, on_epoch=False)
        self.log("train/loss", loss["total"], on_step=True, on_epoch=False, prog_bar=True)
        return loss["total"]

    def validation_step(self, batch, batch_idx):
        image, target = batch
        outs = self.net(image)
        loss = pose3d_loss(outs, target, self.hparams.w_2d, self.hparams.w_loc, self.hparams.w_sup,
                           loc_mask=target["loc_mask"])
        self.log("val/loss", loss["total"], on_step=False, on_epoch=True, batch_size=image.shape[0])
        last = {k: v.detach().cpu().numpy() for k, v in outs[-1].items()}
        self._val.append(last)

    def on_validation_epoch_end(self) -> None:
        dm = self.trainer.datamodule if self.trainer is not None else None
        if dm is None or not self._val or self.hparams.K is None:
            self._val.clear()
            return
        maps = {k: np.concatenate([v[k] for v in self._val]) for k in self._val[0]}
        self._val.clear()
        ds = dm.dataset("val")
        rec = _records_from_maps(maps, ds.frames[: len(maps["heatmaps"])], np.asarray(self.hparams.K), ("depth",))
        found = rec[rec["matched"]]
        mpjpe = float(found["mpjpe_mm"].mean()) if len(found) else 1e4
        self.log("val/mpjpe_mm", mpjpe, on_epoch=True)
        self.log("val/detected", float(rec["matched"].mean()) if len(rec) else 0.0, on_epoch=True)

    def configure_optimizers(self):
        opt = torch.optim.Adam(self.parameters(), lr=self.hparams.lr, weight_decay=self.hparams.weight_decay)
        steps = self.trainer.max_steps if self.trainer is not None else None
        if self.hparams.scheduler == "none" or not steps or steps <= 0:
            return opt
        sched = torch.optim.lr_scheduler.CosineAnnealingLR(opt, T_max=steps)
        return {"optimizer": opt, "lr_scheduler": {"scheduler": sched, "interval": "step"}}


# ------------------------------------------------------------------------------------------ evaluation
def match_people(true_2d: np.ndarray, true_ok: np.ndarray, pred_2d: np.ndarray, pred_ok: np.ndarray,
                 match_px: float = 20.0) -> list[tuple[int, int]]:
    """Pairs ``(true person, predicted person)``: Hungarian assignment (scipy) on the mean pixel distance over
    the joints both have (``true_ok``: inside the image; ``pred_ok``: detected); pairs sharing no joint or
    further than ``match_px`` apart are dropped."""
    if len(true_2d) == 0 or len(pred_2d) == 0:
        return []
    C = mean_joint_distances(true_2d, pred_2d, true_ok, pred_ok)
    C = np.where(np.isfinite(C), C, 1e6)
    rows, cols = linear_sum_assignment(C)
    return [(int(i), int(j)) for i, j in zip(rows, cols) if C[i, j] <= match_px]


def _records_from_maps(maps: dict, frames: list[dict], K: np.ndarray, orders=("depth", "paf"),
                       match_px: float = 20.0, root: int = 1, timings: list | None = None) -> pd.DataFrame:
    rows = []
    for k, f in enumerate(frames):
        j2, j3, vis = f["joints_2d"], f["joints_3d"], f["visible"]
        inside = np.isfinite(j2).all(-1)
        levels = occlusion_level(vis)
        for order in orders:
            t0 = time.perf_counter()
            people = associate(maps["heatmaps"][k], maps["pafs"][k], maps["locmaps"][k], K, order=order)
            if timings is not None:
                timings.append({"order": order, "n_people": f["n_people"], "ms": 1e3 * (time.perf_counter() - t0)})
            p2 = np.array([q.joints_2d for q in people]).reshape(-1, j2.shape[1], 2)
            pok = np.array([q.detected for q in people]).reshape(-1, j2.shape[1])
            pairs = dict(match_people(j2, inside, p2, pok, match_px))
            for i in range(len(j2)):
                row = {"scene": f["scene"], "frame": f["frame"], "n_people": f["n_people"], "person": i,
                       "order": order, "occlusion": float(levels[i]), "occlusion_bin": occlusion_bin(levels[i]),
                       "found_people": len(people), "matched": i in pairs}
                if i in pairs:
                    q = people[pairs[i]]
                    err = 1e3 * np.linalg.norm(q.joints_3d - j3[i], axis=-1)
                    rel = 1e3 * np.linalg.norm((q.joints_3d - q.joints_3d[root]) - (j3[i] - j3[i, root]), axis=-1)
                    row.update(mpjpe_mm=float(err.mean()), mpjpe_rel_mm=float(rel.mean()),
                               mpjpe_visible_mm=float(err[vis[i]].mean()) if vis[i].any() else np.nan,
                               mpjpe_hidden_mm=float(err[~vis[i]].mean()) if (~vis[i]).any() else np.nan,
                               joints_detected=int(q.detected.sum()))
                rows.append(row)
    return pd.DataFrame(rows)


@torch.no_grad()
def evaluate_pose3d(net: Pose3DNet, dataset: SceneFrames, orders=("depth", "paf"), batch_size: int = 8,
                    match_px: float = 20.0) -> tuple[pd.DataFrame, pd.DataFrame]:
    """``(records, timings)``: one row per true person, frame and association order (see the module doc);
    and the association time per frame and order (ms)."""
    net = net.eval()
    K = dataset.camera.intrinsics.K
    recs, timings = [], []
    for s in range(0, len(dataset), batch_size):
        idx = range(s, min(s + batch_size, len(dataset)))
        x = torch.from_numpy(np.stack([dataset.images[k].astype(np.float32) for k in idx]))
        o = net.predict(x)
        maps = {k: v.numpy() for k, v in o.items()}
        recs.append(_records_from_maps(maps, [dataset.frames[k] for k in idx], K, orders, match_px, timings=timings))
    return pd.concat(recs, ignore_index=True), pd.DataFrame(timings)


def summarise(records: pd.DataFrame) -> dict[str, pd.DataFrame]:
    """Tables ``overall``, ``by_occlusion``, ``by_people`` (per order): detected share, MPJPE (mm, matched
    people), root-relative MPJPE, MPJPE of visible / hidden joints, people counted."""

    def agg(g):
        m = g[g["matched"]]
        return pd.Series({"people": len(g), "detected_pct": 100.0 * g["matched"].mean(),
                          "mpjpe_mm": m["mpjpe_mm"].mean() if len(m) else np.nan,
                          "mpjpe_rel_mm": m["mpjpe_rel_mm"].mean() if len(m) else np.nan,
                          "mpjpe_visible_mm": m["mpjpe_visible_mm"].mean() if len(m) else np.nan,
                          "mpjpe_hidden_mm": m["mpjpe_hidden_mm"].mean() if len(m) else np.nan})

    bins = list(OCCLUSION_BINS)
    out = {"overall": records.groupby("order", sort=False).apply(agg, include_groups=False).reset_index()}
    occ = records.groupby(["order", "occlusion_bin"], sort=False).apply(agg, include_groups=False).reset_index()
    occ["occlusion_bin"] = pd.Categorical(occ["occlusion_bin"], bins, ordered=True)
    out["by_occlusion"] = occ.sort_values(["order", "occlusion_bin"]).reset_index(drop=True)
    out["by_people"] = (records.groupby(["order", "n_people"], sort=False).apply(agg, include_groups=False)
                        .reset_index().sort_values(["order", "n_people"]).reset_index(drop=True))
    return out


def order_comparison(records: pd.DataFrame) -> pd.DataFrame:
    """Depth priority vs PAF order side by side, per occlusion level: detected %, MPJPE and their differences."""
    occ = summarise(records)["by_occlusion"]
    allr = summarise(records)["overall"].assign(occlusion_bin="all")
    t = pd.concat([occ, allr], ignore_index=True)
    wide = t.pivot_table(index="occlusion_bin", columns="order", values=["people", "detected_pct", "mpjpe_mm"],
                         observed=False)
    rows = []
    for b in [*OCCLUSION_BINS, "all"]:
        if b not in wide.index:
            continue
        r = wide.loc[b]
        d = {"occlusion": b, "people": int(r[("people", "depth")]) if ("people", "depth") in r else 0}
        for o in ("depth", "paf"):
            d[f"detected_pct_{o}"] = r.get(("detected_pct", o), np.nan)
            d[f"mpjpe_mm_{o}"] = r.get(("mpjpe_mm", o), np.nan)
        d["mpjpe_gain_mm"] = d["mpjpe_mm_paf"] - d["mpjpe_mm_depth"]
        rows.append(d)
    return pd.DataFrame(rows)


# ------------------------------------------------------------------------------------------ checkpoints
def load_pose3d_net(path) -> Pose3DNet:
    """The :class:`Pose3DNet` of a ``hriml-train task=pose3d`` checkpoint (``weights_only=True``), eval mode."""
    ckpt = load_checkpoint(path)
    hp = ckpt.get("hyper_parameters") or {}
    if hp.get("kind") != MODEL_KIND:
        raise ValueError(f"ckpt={path}: expected an hriml 3D pose CNN checkpoint (kind {MODEL_KIND!r}), found kind "
                         f"{hp.get('kind')!r}")
    net = Pose3DNet(**(hp.get("net") or {}))
    state = {k[4:]: v for k, v in ckpt["state_dict"].items() if k.startswith("net.")}
    try:
        net.load_state_dict(state)
    except RuntimeError as e:
        raise ValueError(f"ckpt={path}: weights do not fit the network its config describes ({str(e)[:300]})") from None
    return net.eval()


# ------------------------------------------------------------------------------------------ the run
def _plot(tables: dict, records: pd.DataFrame, dataset: SceneFrames, net: Pose3DNet, out: Path) -> list[Path]:
    out.mkdir(parents=True, exist_ok=True)
    paths = []
    occ = tables["by_occlusion"]
    fig = new_figure((10, 3.6))
    ax = fig.subplots(1, 2)
    bins = [b for b in OCCLUSION_BINS if b in set(occ["occlusion_bin"].astype(str))]
    x = np.arange(len(bins))
    for i, o in enumerate(("depth", "paf")):
        g = occ[occ["order"] == o].set_index(occ[occ["order"] == o]["occlusion_bin"].astype(str)).reindex(bins)
        if g["people"].isna().all():
            continue
        ax[0].bar(x + (i - 0.5) * 0.38, g["mpjpe_mm"], 0.38, label=f"{o} order")
        ax[1].bar(x + (i - 0.5) * 0.38, g["detected_pct"], 0.38, label=f"{o} order")
    for a, t in zip(ax, ("MPJPE of detected people (mm)", "people detected (%)")):
        a.set_xticks(x, bins)
        a.set_xlabel("occlusion level (share of joints hidden)")
        a.set_title(t)
        a.legend()
    fig.tight_layout()
    paths.append(save_figure(fig, out / "mpjpe_by_occlusion.png", dpi=110))

    # one test frame with the most people: the input and the recovered skeletons over it
    k = max(range(len(dataset)), key=lambda i: (dataset.frames[i]["n_people"], -i))
    img = dataset.images[k].astype(np.float32)
    with torch.no_grad():
        o = net.predict(torch.from_numpy(img[None]))
    people = associate(o["heatmaps"][0].numpy(), o["pafs"][0].numpy(), o["locmaps"][0].numpy(),
                       dataset.camera.intrinsics.K)
    fig = new_figure((11, 3.4))
    ax = fig.subplots(1, 2)
    ax[0].imshow(img[0], cmap="viridis")
    ax[0].set_title("depth input (m)")
    ax[1].imshow(img[-1], cmap="inferno")
    ax[1].set_title(f"thermal input; {len(people)} people found (truth {dataset.frames[k]['n_people']})")
    limbs = limbs_of()
    f = dataset.frames[k]
    for q in people:
        for a_, b_ in limbs:
            if q.detected[a_] and q.detected[b_]:
                ax[1].plot(q.joints_2d[[a_, b_], 0], q.joints_2d[[a_, b_], 1], "-", color="cyan", lw=1.5)
    for i in range(len(f["joints_2d"])):
        ax[1].plot(f["joints_2d"][i, :, 0], f["joints_2d"][i, :, 1], ".", color="white", ms=3)
    for a in ax:
        a.axis("off")
    fig.tight_layout()
    paths.append(save_figure(fig, out / "example_frame.png", dpi=110))
    return paths


def report_pose3d(ckpt, out: Path, data: dict, evaluate: dict, extra: dict | None = None,
                  test: SceneFrames | None = None) -> dict:
    """Evaluate checkpoint ``ckpt`` on the test scenes of ``data`` (the ``pose3d.data`` config; ``test``: the
    already rendered set) and write ``metrics.json``, ``summary.{csv,md}``, ``by_occlusion.*``,
    ``by_people.*``, ``order_comparison.*``, ``association_time.*``, ``records.csv`` and ``figures/`` into
    ``out``. Returns the metrics. Re-run on a finished run: ``hriml-bench pose3d-reevaluate <run>``."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    net = load_pose3d_net(ckpt)
    if test is None:
        keys = ("frames_per_scene", "fps", "people", "seed", "channels", "t_pose_share")
        test = SceneFrames(int(data["test_scenes"]), split="test", progress=True,
                           **{k: data[k] for k in keys if k in data})
    log.info("evaluating %s on %d test frames", Path(str(ckpt)).name, len(test))
    t_ev = time.perf_counter()
    match_px = float(evaluate.get("match_px", 20.0))
    records, timings = evaluate_pose3d(net, test, match_px=match_px)
    eval_s = time.perf_counter() - t_ev
    atomic_write_text(out / "records.csv", records.to_csv(index=False))
    tables = summarise(records)
    extra = dict(extra or {})
    n_scenes = len({f["scene"] for f in test.frames})
    steps = f" after {extra['steps']} steps ({extra['fit_seconds'] / 60:.1f} min)" if "steps" in extra else ""
    notes = [f"{len(test)} test frames of {n_scenes} scenes (1-4 people, seeds disjoint from training); "
             f"checkpoint {Path(str(ckpt)).name}{steps}",
             "MPJPE: mean 3D joint error (mm, camera frame, all 15 joints, visible or hidden) of the true people "
             f"matched to a found person (mean joint pixel distance <= {match_px:g} px); detected_pct: share of "
             "true people matched; rel: neck aligned",
             "order depth = Algorithm 1's priority by root depth (the seed); order paf = OpenPose's PAF-score order",
             f"command: hriml-train task=pose3d (config in {out / 'config.yaml'}); re-evaluate: "
             f"hriml-bench pose3d-reevaluate {out}"]
    write_table(tables["overall"], out, "summary", "3D pose CNN on the synthetic test scenes", notes)
    write_table(tables["by_occlusion"], out, "by_occlusion", "By occlusion level of the person", notes[:3])
    write_table(tables["by_people"], out, "by_people", "By number of people in the frame", notes[:3])
    write_table(order_comparison(records), out, "order_comparison",
                "Association order: depth priority (seed) vs PAF score",
                notes[:3] + ["mpjpe_gain_mm = MPJPE(paf) - MPJPE(depth): positive where the seed's order is better"])
    tim = timings.groupby(["order", "n_people"])["ms"].median().unstack(0).reset_index()
    write_table(tim, out, "association_time", "Association time on the network's maps (ms per frame, median)",
                ["one Python process, NumPy + SciPy; the frame's maps from the trained network"])
    d = tables["overall"].set_index("order")
    metrics = {"task": "pose3d", **extra, "eval_seconds": eval_s, "best_checkpoint": str(ckpt),
               "test_frames": len(test)}
    for o in d.index:
        for c in ("detected_pct", "mpjpe_mm", "mpjpe_rel_mm", "mpjpe_visible_mm", "mpjpe_hidden_mm"):
            metrics[f"{o}/{c}"] = float(d.loc[o, c])
    for o, g in timings.groupby("order"):
        metrics[f"{o}/association_ms_median"] = float(g["ms"].median())
    if evaluate.get("figures", True):
        _plot(tables, records, test, net, out / "figures")
    atomic_write_text(out / "metrics.json", json.dumps(metrics, indent=2, default=float))
    log.info("test scenes:\n%s\n\n%s", (out / "summary.md").read_text().split("\n\n", 1)[-1],
             (out / "order_comparison.md").read_text().split("\n\n", 1)[-1])
    return metrics
