"""``hriml-bench pose3d-association``: why the seed's depth priority (Algorithm 1) and OpenPose's PAF order
differ, on ground-truth maps and on a trained CNN's maps (issue 17, item 4).

- **Ground-truth maps**: the training targets (:func:`hriml.data.pose3d_targets.encode_targets`: heatmaps,
  PAFs, location maps) of the test scenes, for ``--seeds`` scene seeds (seed ``s`` renders the test scenes of
  ``SceneFrames(seed=1000 s, split="test")``; seed 0 is the CNN's own test set), decoded by every association
  variant of :data:`VARIANTS`. This isolates the association from the network.
- **Error decomposition**: each joint of a matched person is *linked right* (detected at its own peak, within
  6 px), *linked wrong* (at a peak of another person or none; the own joint visible or hidden), *not linked,
  visible* or *not linked, hidden*; per class the count and its share of the summed error. Why visible joints
  go unlinked.
- **Occlusion rendering**: who hides the hidden joints (the own body or another, nearer person) and how
  occluded the nearest person of a frame is (the premise of depth priority); the orders again on targets
  that draw every joint inside the image, hidden or not (a label set like Panoptic's, where the annotation of
  a joint does not depend on its visibility in the camera).
- **Peaks and read-out**: the peak window (``nms``), the threshold ``alpha_d`` and the read-out window.
- With ``--ckpt``: the same on the trained network's maps, and with one of its three map kinds swapped for
  the ground truth (which map makes the orders differ).

Tables ``association_*.{csv,md}`` in ``--out`` (default ``experiments/pose3d``).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd

from hriml.data.pose3d_frames import SceneFrames, pose_limbs
from hriml.data.pose3d_targets import encode_targets
from hriml.data.scenes import OCCLUSION_BINS, occlusion_level
from hriml.perception.pose3d_inference import associate, association_options, find_peaks
from hriml.skeleton import get_layout
from hriml.tables import write_table
from hriml.training.pose3d_module import load_pose3d_net, match_people, occlusion_bin

__all__ = ["VARIANTS", "test_frames", "gt_maps", "cnn_maps", "person_records", "by_occlusion", "error_classes",
           "lost_joint_causes", "occluders", "main"]

#: association variants compared: name -> :func:`associate` keyword arguments
VARIANTS: dict[str, dict] = {
    "seed (Algorithm 1: depth priority)": association_options("seed"),
    "paf (OpenPose order)": association_options("paf"),
    "seed_guided (depth + location-map gate)": association_options("seed_guided"),
    "paf_guided (PAF + location-map gate)": association_options("paf_guided"),
    "seed_guided + bridges 48 px": {**association_options("seed_guided"), "bridge_px": 48.0},
}
SWEEP: dict[str, dict] = {  # peaks, read-out and the gate's tolerance, on the seed's order
    "nms 3 (default)": {}, "nms 5": {"nms": 5}, "alpha_d 0.1": {"alpha_d": 0.1}, "alpha_d 0.5": {"alpha_d": 0.5},
    "read-out 3x3 median": {"readout": 3}, "gate 0.15 m": {"guide_m": 0.15}, "gate 0.5 m": {"guide_m": 0.5},
    "gate 1.0 m": {"guide_m": 1.0},
}
_GT_SWEEP = {k: v for k, v in SWEEP.items() if "readout" not in v}  # ground-truth maps are zero off the joints
_CLASSES = ("linked right", "linked wrong (own joint visible)", "linked wrong (own joint hidden)",
            "not linked (visible)", "not linked (hidden)")
_OK_PX = 6.0  # a linked joint within this many pixels of its true 2D position is at its own peak
_PEOPLE = get_layout("PANOPTIC15")


def test_frames(seed: int, n_scenes: int) -> SceneFrames:
    """The test scenes of scene seed ``seed`` (``SceneFrames(seed=1000 seed, split="test")``), with person ids."""
    return SceneFrames(n_scenes, split="test", seed=1000 * int(seed), keep_person_id=True)


def gt_maps(ds: SceneFrames, draw_hidden: bool = False, loc_radius: int = 1) -> list[dict]:
    """The training targets of every frame; ``draw_hidden``: every joint inside the image drawn, hidden or not;
    ``loc_radius``: the location maps written this many map pixels around each joint (training: 1)."""
    out = []
    for f in ds.frames:
        vis = np.isfinite(f["joints_2d"]).all(-1) if draw_hidden else f["visible"]
        out.append(encode_targets(f["joints_2d"], f["joints_3d"], vis, pose_limbs(), ds.map_hw, loc_radius=loc_radius))
    return out


def cnn_maps(ckpt: Path, ds: SceneFrames, batch: int = 8) -> list[dict]:
    """The trained network's maps of every frame (``heatmaps``, ``pafs``, ``locmaps``, NumPy)."""
    import torch  # only with --ckpt: the ground-truth study needs no network

    net = load_pose3d_net(ckpt)
    out = []
    with torch.no_grad():
        for s in range(0, len(ds), batch):
            x = torch.from_numpy(np.stack([im.astype(np.float32) for im in ds.images[s:s + batch]]))
            o = {k: v.numpy() for k, v in net.predict(x).items()}
            out += [{k: o[k][i] for k in ("heatmaps", "pafs", "locmaps")} for i in range(len(x))]
    return out


def _joint_classes(q, j2_true: np.ndarray, vis: np.ndarray) -> np.ndarray:
    """Per joint of a matched person (:data:`_CLASSES`): 0 linked right, 1 / 2 linked wrong with the own joint
    visible / hidden, 3 / 4 not linked with the own joint visible / hidden."""
    d = np.linalg.norm(q.joints_2d - j2_true, axis=-1)
    right = q.detected & (d < _OK_PX)
    return np.where(right, 0, np.where(q.detected, np.where(vis, 1, 2), np.where(vis, 3, 4)))


def person_records(maps: list[dict], ds: SceneFrames, variants: dict[str, dict]) -> pd.DataFrame:
    """One row per true person, frame and variant: matched, MPJPE (mm), the error of each joint class."""
    K = ds.camera.intrinsics.K
    rows = []
    for m, f in zip(maps, ds.frames):
        j2, j3, vis = f["joints_2d"], f["joints_3d"], f["visible"]
        lev = occlusion_level(vis)
        for name, kw in variants.items():
            people = associate(m["heatmaps"], m["pafs"], m["locmaps"], K, **kw)
            p2 = np.array([q.joints_2d for q in people]).reshape(-1, j2.shape[1], 2)
            pok = np.array([q.detected for q in people]).reshape(-1, j2.shape[1])
            pairs = dict(match_people(j2, np.isfinite(j2).all(-1), p2, pok))
            for i in range(len(j2)):
                row = {"variant": name, "scene": f["scene"], "frame": f["frame"], "person": i,
                       "occlusion": occlusion_bin(lev[i]), "matched": i in pairs}
                if i in pairs:
                    q = people[pairs[i]]
                    err = 1e3 * np.linalg.norm(q.joints_3d - j3[i], axis=-1)
                    cls = _joint_classes(q, j2[i], vis[i])
                    row["mpjpe_mm"] = float(err.mean())
                    for c in range(len(_CLASSES)):
                        row[f"n{c}"], row[f"e{c}"] = int((cls == c).sum()), float(err[cls == c].sum())
                rows.append(row)
    return pd.DataFrame(rows)


def by_occlusion(rec: pd.DataFrame) -> pd.DataFrame:
    """Per variant and occlusion level (and ``all``): people, detected %, MPJPE per seed, their mean and sd."""
    rows = []
    for (v, b), g in pd.concat([rec, rec.assign(occlusion="all")]).groupby(["variant", "occlusion"], sort=False):
        per = g.groupby("seed").apply(lambda s: s.loc[s["matched"], "mpjpe_mm"].mean(), include_groups=False)
        row = {"variant": v, "occlusion": b, "people": len(g) // max(1, g["seed"].nunique()),
               "detected_pct": 100.0 * g["matched"].mean(), "mpjpe_mm": per.mean(), "sd_over_seeds": per.std()}
        row.update({f"mpjpe_seed{s}": x for s, x in per.items()})
        rows.append(row)
    out = pd.DataFrame(rows)
    order = {b: i for i, b in enumerate([*OCCLUSION_BINS, "all"])}
    vorder = {v: i for i, v in enumerate(dict.fromkeys(rec["variant"]))}
    return out.sort_values(["occlusion", "variant"], key=lambda c: c.map(order if c.name == "occlusion" else vorder))




def error_classes(rec: pd.DataFrame) -> pd.DataFrame:
    """Per people (all, moderately occluded), variant and joint class: joints, mean error (mm), the class's
    share of the summed error (%) and its error per matched person (mm: its part of the MPJPE)."""
    rows = []
    m = rec[rec["matched"]]
    for who, sel in (("all", m), ("moderate", m[m["occlusion"] == "moderate"])):
        for v, g in sel.groupby("variant", sort=False):
            total = sum(g[f"e{c}"].sum() for c in range(len(_CLASSES)))
            for c, name in enumerate(_CLASSES):
                n, e = g[f"n{c}"].sum(), g[f"e{c}"].sum()
                rows.append({"people": who, "variant": v, "joint class": name, "joints": int(n),
                             "mean_error_mm": e / max(n, 1), "share_of_error_pct": 100.0 * e / total,
                             "mpjpe_part_mm": e / (15 * len(g))})
    return pd.DataFrame(rows)


def lost_joint_causes(maps: list[dict], ds: SceneFrames, kw: dict) -> pd.DataFrame:
    """Why visible joints of matched people stay unlinked: no peak near them (a merged peak or none), their
    parent in the kinematic chain unlinked (hidden or visible), or a peak and a linked parent but no link."""
    K = ds.camera.intrinsics.K
    parent = dict(_PEOPLE.bones)
    counts: dict[str, int] = {}
    for m, f in zip(maps, ds.frames):
        people = associate(m["heatmaps"], m["pafs"], m["locmaps"], K, **kw)
        peaks = find_peaks(m["heatmaps"], kw.get("alpha_d", 0.3), nms=kw.get("nms", 3))
        p2 = np.array([q.joints_2d for q in people]).reshape(-1, 15, 2)
        pok = np.array([q.detected for q in people]).reshape(-1, 15)
        for i, pi in match_people(f["joints_2d"], np.isfinite(f["joints_2d"]).all(-1), p2, pok):
            q, vis = people[pi], f["visible"][i]
            for j in np.flatnonzero(vis & ~q.detected):
                pk = peaks[j]
                if not len(pk) or np.linalg.norm(pk[:, :2] - f["joints_2d"][i, j], axis=1).min() >= _OK_PX:
                    why = "no peak at the joint (merged with another person's, or below alpha_d)"
                elif not q.detected[parent[j]]:
                    why = "parent unlinked, parent " + ("visible" if vis[parent[j]] else "hidden")
                else:
                    why = "peak and linked parent, but no PAF link"
                counts[why] = counts.get(why, 0) + 1
    n = sum(counts.values())
    return pd.DataFrame([{"cause": k, "joints": v, "share_pct": 100.0 * v / n}
                         for k, v in sorted(counts.items(), key=lambda t: -t[1])])


def occluders(ds: SceneFrames) -> pd.DataFrame:
    """Who hides the hidden joints inside the image (the person seen at the joint's pixel), and the occlusion
    of the nearest person of each multi-person frame against the others (the premise of depth priority)."""
    hid = {"own body": 0, "another person": 0, "room (visibility tolerance)": 0}
    near, far = [], []
    for f in ds.frames:
        pid, j2, vis = f["person_id"], f["joints_2d"], f["visible"]
        H, W = pid.shape
        for p in range(len(j2)):
            for j in np.flatnonzero(np.isfinite(j2[p]).all(-1) & ~vis[p]):
                x, y = np.floor(j2[p, j] + 0.5).astype(int)
                o = pid[min(max(y, 0), H - 1), min(max(x, 0), W - 1)]
                hid["own body" if o == p else "room (visibility tolerance)" if o < 0 else "another person"] += 1
        if len(j2) > 1:
            lev = occlusion_level(vis)
            k = int(np.argmin(f["joints_3d"][:, 0, 2]))  # nearest neck
            near.append(lev[k])
            far += [lev[i] for i in range(len(j2)) if i != k]
    n = sum(hid.values())
    rows = [{"quantity": f"hidden joints hidden by: {k}", "value": 100.0 * v / n, "unit": "% of hidden"}
            for k, v in hid.items()]
    rows += [{"quantity": "occlusion of the nearest person (multi-person frames)", "unit": "% joints hidden",
              "value": 100 * np.mean(near) if near else np.nan},
             {"quantity": "occlusion of the other people", "unit": "% joints hidden",
              "value": 100 * np.mean(far) if far else np.nan}]
    return pd.DataFrame(rows)


def _swapped(cnn: list[dict], gt: list[dict], kind: str) -> list[dict]:
    """The network's maps with one kind (``heatmaps``, ``pafs`` or ``locmaps``) replaced by the ground truth."""
    return [{**c, kind: g[kind]} for c, g in zip(cnn, gt)]


_PAIR = {k: VARIANTS[k] for k in list(VARIANTS)[:2]}  # the seed's order and OpenPose's


def _study(ds: SceneFrames, seed: int, ckpt: Path | None) -> dict[str, pd.DataFrame]:
    """All record sets of one scene seed (ground truth, drawn-hidden targets, sweep; the CNN's with ``ckpt``)."""
    gt = gt_maps(ds)
    out = {"gt": person_records(gt, ds, VARIANTS), "gt_sweep": person_records(gt, ds, _GT_SWEEP),
           "gt_hidden_drawn": person_records(gt_maps(ds, draw_hidden=True), ds, _PAIR),
           "lost": pd.concat([lost_joint_causes(gt, ds, kw).assign(variant=v) for v, kw in list(VARIANTS.items())[:3]]),
           "occluders": occluders(ds)}
    if ckpt is not None:
        cnn = cnn_maps(ckpt, ds)
        out["cnn"] = person_records(cnn, ds, VARIANTS)
        out["cnn_sweep"] = person_records(cnn, ds, SWEEP)
        wide = gt_maps(ds, loc_radius=3)  # ideal location maps that a peak one or two pixels off still reads
        out["cnn_swaps"] = pd.concat([person_records(_swapped(cnn, src, k), ds, _PAIR).assign(swap=f"ground-truth {k}")
                                      for k, src in (("heatmaps", gt), ("pafs", gt), ("locmaps", wide))])
    return {k: v.assign(seed=seed) for k, v in out.items()}


def _pooled_gain(sums: np.ndarray, cnts: np.ndarray, w: np.ndarray) -> float:
    """MPJPE(paf) - MPJPE(seed) over scenes weighted ``w`` (``sums``, ``cnts``: per scene, the two orders)."""
    return float((w @ sums[:, 1]) / (w @ cnts[:, 1]) - (w @ sums[:, 0]) / (w @ cnts[:, 0]))


def _gap_row(g: pd.DataFrame, names: list[str], n_boot: int) -> dict:
    t = g.groupby(["seed", "scene", "variant"])["mpjpe_mm"].agg(["sum", "count"]).unstack("variant").dropna()
    sums, cnts = t["sum"][names].to_numpy(), t["count"][names].to_numpy()
    rng = np.random.default_rng(0)
    boots = [_pooled_gain(sums, cnts, np.bincount(rng.integers(0, len(t), len(t)), minlength=len(t)))
             for _ in range(n_boot)]
    row = {"people_matched": len(g) // 2, "mpjpe_seed_order": sums[:, 0].sum() / cnts[:, 0].sum(),
           "mpjpe_paf_order": sums[:, 1].sum() / cnts[:, 1].sum(), "gain_mm": _pooled_gain(sums, cnts, np.ones(len(t))),
           "gain_lo90": np.percentile(boots, 5), "gain_hi90": np.percentile(boots, 95)}
    for sd, gs in g.groupby("seed"):
        mm = gs.groupby("variant")["mpjpe_mm"].mean()
        row[f"gain_seed{sd}"] = mm.get(names[1], np.nan) - mm.get(names[0], np.nan)
    return row


def _gap(rec: pd.DataFrame, by: list[str], n_boot: int = 1000) -> pd.DataFrame:
    """The seed's order against OpenPose's: MPJPE of each (pooled over seeds), ``gain_mm = paf - seed``
    (positive: the seed's order is better), the gain per seed, and a 90 % interval of the pooled gain from a
    bootstrap over scenes (seed, scene), both orders resampled together (paired)."""
    names = list(_PAIR)
    m = rec[rec["matched"] & rec["variant"].isin(names)]
    if "occlusion" in by:
        m = pd.concat([m, m.assign(occlusion="all")])
    rows = []
    for key, g in m.groupby(by, sort=False):
        rows.append({**dict(zip(by, key if isinstance(key, tuple) else (key,))), **_gap_row(g, names, n_boot)})
    out = pd.DataFrame(rows)
    order = {b: i for i, b in enumerate([*OCCLUSION_BINS, "all"])}
    return out.sort_values(by, key=lambda c: c.map(order if c.name == "occlusion" else
                                                   {v: i for i, v in enumerate(dict.fromkeys(c))}))


_GAP_SOURCES = {"gt": "ground-truth maps", "gt_hidden_drawn": "ground-truth maps, hidden joints drawn",
                "cnn": "CNN"}


def _write(res: dict[str, pd.DataFrame], out: Path, notes: list[str]) -> None:
    """The tables of :func:`_study`'s pooled record sets."""
    write_table(by_occlusion(res["gt"]), out, "association_gt_maps",
                "Association on ground-truth maps: MPJPE (mm) by occlusion level", notes, ".1f")
    for k in ("gt", "cnn"):
        if k in res:
            write_table(error_classes(res[k]), out, f"association_{k}_errors", f"{_GAP_SOURCES[k]}: where the error "
                        "is, by joint class (all seeds; linked right = at its own peak, within 6 px)", notes, ".1f")
    lost = res["lost"].groupby(["variant", "cause"], sort=False)["joints"].sum().reset_index()
    lost["share_pct"] = 100 * lost["joints"] / lost.groupby("variant")["joints"].transform("sum")
    write_table(lost, out, "association_gt_lost_joints",
                "Ground-truth maps: why visible joints of found people stay unlinked (all seeds)", notes, ".1f")
    occ = res["occluders"].groupby(["quantity", "unit"], sort=False)["value"].agg(["mean", "std"]).reset_index()
    write_table(occ.rename(columns={"mean": "value", "std": "sd_over_seeds"}), out, "association_occluders",
                "Occlusion rendering: who hides the hidden joints; how occluded the nearest person is", notes, ".1f")
    write_table(by_occlusion(res["gt_hidden_drawn"]), out, "association_hidden_drawn",
                "The two orders on targets that draw hidden joints too (heatmaps, PAFs, location maps)", notes, ".1f")
    gaps = [_gap(res[k], ["occlusion"]).assign(maps=name) for k, name in _GAP_SOURCES.items() if k in res]
    if "cnn_swaps" in res:
        gaps += [_gap(g, ["occlusion"]).assign(maps=f"CNN, {sw}") for sw, g in res["cnn_swaps"].groupby("swap")]
    write_table(pd.concat(gaps), out, "association_order_gap", "Depth priority (seed) vs PAF order: paired MPJPE "
                "(mm) by occlusion; gain = PAF - seed (positive: the seed's order is better)", notes, ".1f")
    sweep = {"gt": res["gt_sweep"], **({"cnn": res["cnn_sweep"]} if "cnn_sweep" in res else {})}
    write_table(pd.concat([by_occlusion(r).assign(maps=k) for k, r in sweep.items()]), out, "association_sweep",
                "Peak window, threshold, read-out window and gate tolerance (the seed's order; the 3x3 read-out "
                "only on the CNN's maps: the targets are zero off the joints)", notes, ".1f")
    if "cnn" in res:
        write_table(by_occlusion(res["cnn"]), out, "association_cnn",
                    "Association on the trained CNN's maps: MPJPE (mm) by occlusion level", notes, ".1f")
        pair = {k: r[r["variant"].isin(_PAIR)] for k, r in res.items() if k in ("cnn", "gt")}
        sw = pd.concat([pair["cnn"].assign(swap="none (the CNN's maps)"), res["cnn_swaps"],
                        pair["gt"].assign(swap="all (ground truth)")])
        write_table(_gap(sw, ["swap", "occlusion"]), out, "association_cnn_swaps",
                    "The CNN's maps with one kind swapped for the ground truth: MPJPE (mm) of the two orders",
                    notes, ".1f")


def main(argv=None) -> int:
    """``hriml-bench pose3d-association [--seeds 0 1 2] [--scenes 48] [--ckpt best.ckpt] [--out DIR]``."""
    ap = argparse.ArgumentParser(prog="hriml-bench pose3d-association", description=__doc__.split("\n\n")[0])
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2], help="scene seeds of the test scenes")
    ap.add_argument("--scenes", type=int, default=48, help="test scenes per seed (8 frames each)")
    ap.add_argument("--ckpt", type=Path, default=None, help="a hriml-train task=pose3d checkpoint: its maps too")
    ap.add_argument("--ckpt-note", default="", help="how the checkpoint was trained (written under the tables)")
    ap.add_argument("--out", type=Path, default=Path("experiments/pose3d"))
    a = ap.parse_args(argv)
    if a.ckpt is not None and not a.ckpt.is_file():
        ap.error(f"--ckpt {a.ckpt}: no such checkpoint")
    if a.scenes < 1:
        ap.error("--scenes must be >= 1")
    t0 = time.perf_counter()
    parts = [_study(test_frames(s, a.scenes), s, a.ckpt) for s in a.seeds]
    res = {k: pd.concat([p[k] for p in parts], ignore_index=True) for k in parts[0]}
    notes = [f"{a.scenes} test scenes x 8 frames per scene seed (1-4 people), scene seeds {a.seeds} "
             "(seed s = SceneFrames(seed=1000 s, split='test'); seed 0 is the CNN's test set); "
             "mpjpe_seed<s>: per scene seed, mpjpe_mm their mean, sd_over_seeds their standard deviation",
             "MPJPE (Eq. 24): mean 3D error of all 15 joints (camera frame) of the true people matched to a found "
             "person (mean joint pixel distance <= 20 px); detected_pct: share matched; people: per seed",
             "ground-truth maps = the training targets (encode_targets) of the test frames; the CNN's maps: "
             + (f"{a.ckpt} ({a.ckpt_note})" if a.ckpt else "not run (no --ckpt)"),
             f"{time.perf_counter() - t0:.0f} s; command: hriml-bench pose3d-association "
             + " ".join(sys.argv[2:] if argv is None else argv)]
    _write(res, a.out, notes)
    for stem in ("association_gt_maps", "association_cnn", "association_cnn_swaps"):
        if (a.out / f"{stem}.md").is_file():
            print((a.out / f"{stem}.md").read_text())
    return 0
