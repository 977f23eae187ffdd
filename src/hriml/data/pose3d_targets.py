"""Training targets of the multi-person 3D pose CNN (seed 002 §3.3.1): keypoint heatmaps, part affinity
fields and location maps, from the 2D / 3D ground truth of a frame, at the network's output resolution.

- Heatmaps (Cao et al. 2017, OpenPose): per joint, the maximum over people of a Gaussian of ``sigma`` map
  pixels at each visible joint.
- PAFs (ibid.): per limb two maps (x, y), the limb's unit vector (image plane) on the pixels within
  ``paf_width`` map pixels of the segment between its two visible joints, averaged where people overlap.
- Location maps: per joint three maps (x, y, z camera frame, metres), written with the read-out redundancy
  of occlusion-robust pose maps (Mehta et al. 2018, "Single-shot multi-person 3D pose estimation from
  monocular RGB", which the seed cites as [43]: "the position of the limb can be read from any 2D joint of
  the corresponding limb"): around the root (neck) pixel every joint of the person is written (the base
  pose Algorithm 1 reads there); around each joint of a limb (an arm or a leg: shoulder-elbow-wrist,
  hip-knee-ankle) every joint of that limb; around any other joint its own position. Pixels are those
  within ``loc_radius`` map pixels; where two people claim a pixel, the nearer one (smaller z) wins.
  ``loc_mask (N, h, w)`` marks the written pixels of each joint's three channels.

Hand-written: these encodings are a few lines of NumPy each; no light library provides them.
"""

from __future__ import annotations

import numpy as np

from hriml.skeleton import get_layout

__all__ = ["encode_targets", "readout_groups", "ROOT", "LIMBS_PANOPTIC15"]

ROOT = "neck"
#: the four limbs of PANOPTIC15 whose joints share their read-out (root side first)
LIMBS_PANOPTIC15 = (("l_shoulder", "l_elbow", "l_wrist"), ("r_shoulder", "r_elbow", "r_wrist"),
                    ("l_hip", "l_knee", "l_ankle"), ("r_hip", "r_knee", "r_ankle"))


def readout_groups(layout: str = "PANOPTIC15") -> list[list[int]]:
    """For each joint j, the joints whose 3D positions are written around j's pixel (see the module doc)."""
    lay = get_layout(layout)
    groups = [[j] for j in range(lay.n_joints)]
    for limb in LIMBS_PANOPTIC15:
        idx = [lay.index(n) for n in limb if n in lay.joints]
        for j in idx:
            groups[j] = idx
    groups[lay.index(ROOT)] = list(range(lay.n_joints))
    return groups


def encode_targets(joints_2d: np.ndarray, joints_3d: np.ndarray, visible: np.ndarray, limbs, map_hw: tuple[int, int],
                   stride: int = 8, sigma: float = 1.0, paf_width: float = 1.0, loc_radius: int = 1,
                   groups: list[list[int]] | None = None) -> dict:
    """``joints_2d (P, N, 2)`` image pixels, ``joints_3d (P, N, 3)`` camera metres, ``visible (P, N)`` ->
    ``heatmaps (N, h, w)``, ``pafs (2 L, h, w)``, ``locmaps (3 N, h, w)``, ``loc_mask (N, h, w)`` float32.

    Pixel centres of the maps sit at image coordinates ``(i + 0.5) * stride - 0.5``. A frame with no person
    gives all-zero maps.
    """
    j2 = np.asarray(joints_2d, dtype=np.float64)
    j3 = np.asarray(joints_3d, dtype=np.float64)
    vis = np.asarray(visible, dtype=bool)
    if j2.ndim != 3 or j2.shape[-1] != 2 or j3.shape != j2.shape[:2] + (3,) or vis.shape != j2.shape[:2]:
        raise ValueError(f"encode_targets: expected joints_2d (P, N, 2), joints_3d (P, N, 3), visible (P, N); got "
                         f"{j2.shape}, {j3.shape}, {vis.shape}")
    vis = vis & np.isfinite(j2).all(-1) & np.isfinite(j3).all(-1)
    P, N = vis.shape
    h, w = map_hw
    limbs = list(limbs)
    L = len(limbs)
    ys, xs = np.mgrid[0:h, 0:w].astype(np.float64)
    m = (j2 + 0.5) / stride - 0.5  # joints in map pixel coordinates
    heat = np.zeros((N, h, w))
    paf = np.zeros((2 * L, h, w))
    paf_n = np.zeros((L, h, w))
    loc = np.zeros((3 * N, h, w))
    loc_z = np.full((N, h, w), np.inf)  # depth of the person owning each (channel, pixel): nearer wins
    groups = groups if groups is not None else (readout_groups() if N == 15 else [[j] for j in range(N)])
    for p in range(P):
        for j in range(N):
            if not vis[p, j]:
                continue
            d2 = (xs - m[p, j, 0]) ** 2 + (ys - m[p, j, 1]) ** 2
            heat[j] = np.maximum(heat[j], np.exp(-d2 / (2.0 * sigma**2)))
            near = d2 <= loc_radius**2 + 1e-9
            z_owner = j3[p, j, 2]
            for k in groups[j]:  # the joints readable at j's pixels
                win = near & (z_owner < loc_z[k])
                loc_z[k][win] = z_owner
                for c in range(3):
                    loc[3 * k + c][win] = j3[p, k, c]
        for li, (a, b) in enumerate(limbs):
            if not (vis[p, a] and vis[p, b]):
                continue
            v = m[p, b] - m[p, a]
            length = float(np.hypot(*v))
            if length < 1e-9:
                continue
            u = v / length
            rx, ry = xs - m[p, a, 0], ys - m[p, a, 1]
            along = rx * u[0] + ry * u[1]
            across = np.abs(rx * u[1] - ry * u[0])
            on = (along >= -paf_width) & (along <= length + paf_width) & (across <= paf_width)
            paf[2 * li][on] += u[0]
            paf[2 * li + 1][on] += u[1]
            paf_n[li][on] += 1
    cnt = np.maximum(paf_n, 1.0).repeat(2, axis=0)
    paf = paf / cnt
    return {"heatmaps": heat.astype(np.float32), "pafs": paf.astype(np.float32), "locmaps": loc.astype(np.float32),
            "loc_mask": np.isfinite(loc_z).astype(np.float32)}
