"""From the 3D pose CNN's maps to people: peaks, PAF grouping, and the priority-redundancy association of the
MHRI seed (``../shared/seeds/002_4aff0bbf65384545.txt`` §3.3.3, Algorithm 1, Eq. 7).

1. **Peaks.** Local maxima (3 x 3) of each heatmap above ``alpha_d``, refined to sub-pixel by a parabola
   through the log of the three neighbours in x and in y (exact for a Gaussian peak), in image pixels.
2. **Roots.** Every neck peak above ``alpha_d`` is a person (the seed's root joint); its root depth is the
   neck's z read from the location maps at the neck pixel.
3. **Priority** (Algorithm 1, line 6): people are ordered by root depth, near to far, so the unoccluded
   people take their joints first; ``order="paf"`` instead builds the skeletons OpenPose's way (every
   connection of a limb ranked by its PAF score over all people), the baseline the issue compares with.
4. **Joints down the kinematic chain**: for each limb (parent -> child of the layout's tree, from the root
   outward) a person takes the free child peak with the best PAF line integral from its parent; a taken
   peak is not given to a farther person. A connection counts only when it passes OpenPose's two tests
   (Cao et al. 2017, their released code): at least ``min_frac`` (0.8) of the samples along the segment have
   ``PAF . u > paf_min``, and the integral with the length prior ``min(0.5 H / |d| - 1, 0)`` (``H`` the image
   height, ``|d|`` the segment's length in pixels) stays above ``paf_min`` — without them a hidden limb of one
   person links to a far peak of another.
4b. **Location-map guidance** (an option, not in the seed: ``guide_m``; presets ``seed_guided``,
   ``paf_guided``). Every link to a peak must agree with the person's own location maps: the joint's 3D
   position read at the peak lies within ``guide_m`` metres of where the person's base pose (or its limb's
   read-out) puts it, so a peak whose maps belong to someone else is refused. With ``bridge_px`` a joint that
   no PAF link reached (a hidden parent breaks the chain) may still take a free peak within ``bridge_px``
   pixels of its expected image position that passes the same test (after every PAF link of the limb).
   On ground-truth maps this removes nearly all wrong links (``experiments/pose3d/README.md``).
5. **Redundancy.** The base pose is read from all location maps at the root pixel (the whole body is
   written there, :mod:`hriml.data.pose3d_targets`); each limb (arm, leg) is then re-read at its first
   detected joint from the root (the limb's joints are written there); other detected joints are read at
   their own pixel. A joint that was not detected keeps the value read for it at the root or limb pixel.
6. **Eq. 7**: a detected joint's 3D position is re-projected from its 2D pixel and its depth,
   ``[X, Y, Z] = Z K^-1 [x, y, 1]``.

Options beyond Algorithm 1: the peak window ``nms`` and the read-out window ``readout`` (a window median).
Named settings: :data:`ASSOCIATION_PRESETS` (``seed`` = Algorithm 1 as written, the default).

Returns a list of people (near to far) with 2D joints and confidences, 3D joints (camera frame, metres)
and which joints were detected. A frame without a neck above ``alpha_d`` gives an empty list.

Hand-written: the seed's own algorithm; the PAF line integral follows Cao et al. (2017).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hriml.data.pose3d_targets import LIMBS_PANOPTIC15, ROOT
from hriml.skeleton import get_layout

__all__ = ["Person3D", "find_peaks", "paf_score", "paf_scores", "paf_samples", "associate", "ASSOCIATION_PRESETS",
           "association_options"]


@dataclass
class Person3D:
    joints_2d: np.ndarray  # (N, 2) image pixels (NaN where not detected)
    confidence: np.ndarray  # (N,) heatmap score, 0 where not detected
    joints_3d: np.ndarray  # (N, 3) camera frame, metres
    detected: np.ndarray  # (N,) bool
    root_depth: float


def _to_image(v: float, stride: int) -> float:
    return (v + 0.5) * stride - 0.5


def find_peaks(heatmaps: np.ndarray, alpha_d: float = 0.3, stride: int = 8, nms: int = 3) -> list[np.ndarray]:
    """Per joint an array ``(K, 3)`` of peaks ``(x, y, score)`` in image pixels, best first; a peak is the
    maximum of its ``nms x nms`` neighbourhood (map pixels, odd)."""
    hm = np.asarray(heatmaps, dtype=np.float64)
    if hm.ndim != 3:
        raise ValueError(f"heatmaps: expected (N, h, w), got {hm.shape}")
    if nms < 1 or nms % 2 == 0:
        raise ValueError(f"nms: expected an odd window size >= 1 (map pixels), got {nms!r}")
    N, h, w = hm.shape
    # local maxima of the nms x nms neighbourhood (as scipy's maximum_filter would find), tested only at the
    # few pixels above alpha_d: a pixel is a peak when no neighbour is higher (outside the map counts as -inf)
    js, ys, xs = np.nonzero(hm > alpha_d)
    r = nms // 2
    pad = np.pad(hm, ((0, 0), (r, r), (r, r)), constant_values=-np.inf)
    centre = hm[js, ys, xs]
    keep = np.ones(len(js), dtype=bool)
    for oy in range(nms):
        for ox in range(nms):
            if oy != r or ox != r:
                keep &= centre >= pad[js, ys + oy, xs + ox]
    js, ys, xs = js[keep], ys[keep], xs[keep]

    def lg(a):
        return np.log(np.maximum(a, 1e-12))

    def offset(a, b, c):  # vertex of the parabola through (-1, a), (0, b), (1, c)
        den = a - 2 * b + c
        return np.where(den < 0, 0.5 * (a - c) / np.where(den < 0, den, -1.0), 0.0)

    inx = (xs > 0) & (xs < w - 1)
    iny = (ys > 0) & (ys < h - 1)
    xm, xp = np.clip(xs - 1, 0, w - 1), np.clip(xs + 1, 0, w - 1)
    ym, yp = np.clip(ys - 1, 0, h - 1), np.clip(ys + 1, 0, h - 1)
    l0 = lg(hm[js, ys, xs])
    dx = np.where(inx, offset(lg(hm[js, ys, xm]), l0, lg(hm[js, ys, xp])), 0.0)
    dy = np.where(iny, offset(lg(hm[js, ym, xs]), l0, lg(hm[js, yp, xs])), 0.0)
    rows = np.stack([_to_image(xs + np.clip(dx, -0.5, 0.5), stride), _to_image(ys + np.clip(dy, -0.5, 0.5), stride),
                     hm[js, ys, xs]], axis=-1) if len(js) else np.zeros((0, 3))
    out = []
    for j in range(N):
        arr = rows[js == j]
        out.append(arr[np.argsort(-arr[:, 2], kind="stable")])
    return out


def _sample(maps: np.ndarray, x_img: float, y_img: float, stride: int) -> np.ndarray:
    """Nearest map pixel's values ``(C,)`` at an image point."""
    h, w = maps.shape[1:]
    ix = min(max(int(round((x_img + 0.5) / stride - 0.5)), 0), w - 1)  # builtins: np.clip on scalars is slow
    iy = min(max(int(round((y_img + 0.5) / stride - 0.5)), 0), h - 1)
    return maps[:, iy, ix]


_TS: dict[int, np.ndarray] = {}  # sample positions along a segment, per sample count


def paf_scores(paf_xy: np.ndarray, A: np.ndarray, B: np.ndarray, stride: int = 8, samples: int = 10) -> np.ndarray:
    """PAF line integrals (Cao et al. 2017, Eq. 10), all pairs: ``A (P, 2)`` to ``B (K, 2)`` image points ->
    ``(P, K)``, the mean of ``PAF . u`` over ``samples`` points of each segment (nearest map pixel)."""
    vals, n = paf_samples(paf_xy, A, B, stride, samples)
    return np.where(n > 1e-9, vals.mean(axis=-1), 0.0)


def paf_samples(paf_xy: np.ndarray, A: np.ndarray, B: np.ndarray, stride: int = 8,
                samples: int = 10) -> tuple[np.ndarray, np.ndarray]:
    """``(vals (P, K, samples), length (P, K))``: ``PAF . u`` at the sample points of every segment ``A -> B``
    and the segments' lengths in image pixels (see :func:`paf_scores`)."""
    A, B = np.asarray(A, dtype=np.float64).reshape(-1, 2), np.asarray(B, dtype=np.float64).reshape(-1, 2)
    h, w = paf_xy.shape[1:]
    v = B[None, :, :] - A[:, None, :]  # (P, K, 2)
    n = np.sqrt((v * v).sum(-1))
    u = v / np.maximum(n, 1e-9)[..., None]
    ts = _TS.get(samples)
    if ts is None:
        ts = _TS.setdefault(samples, np.linspace(0.0, 1.0, samples))
    pts = A[:, None, None, :] + ts[None, None, :, None] * v[:, :, None, :]  # (P, K, S, 2)
    ix = np.minimum(np.maximum(np.rint((pts[..., 0] + 0.5) / stride - 0.5).astype(int), 0), w - 1)
    iy = np.minimum(np.maximum(np.rint((pts[..., 1] + 0.5) / stride - 0.5).astype(int), 0), h - 1)
    vals = paf_xy[0][iy, ix] * u[..., None, 0] + paf_xy[1][iy, ix] * u[..., None, 1]
    return vals, n


def paf_score(paf_xy: np.ndarray, a: np.ndarray, b: np.ndarray, stride: int = 8, samples: int = 10) -> float:
    """PAF line integral from image point ``a`` to ``b`` (see :func:`paf_scores`)."""
    return float(paf_scores(paf_xy, a, b, stride, samples)[0, 0])


def _chain(layout) -> list[tuple[int, int]]:
    """Limbs (parent, child) ordered outward from the root (breadth first)."""
    lay = get_layout(layout)
    root = lay.index(ROOT)
    order, frontier = [], [root]
    children = {i: [c for c, p in lay.bones if p == i] for i in range(lay.n_joints)}
    while frontier:
        nxt = []
        for p in frontier:
            for c in children[p]:
                order.append((p, c))
                nxt.append(c)
        frontier = nxt
    return order


#: named association settings (the config value ``association``, see :func:`association_options`):
#: ``seed`` is Algorithm 1 as written (priority by root depth), ``paf`` OpenPose's PAF-score order, and the
#: ``*_guided`` variants add the location-map gate ``guide_m`` (module doc, step 4b; ``experiments/pose3d/``)
ASSOCIATION_PRESETS: dict[str, dict] = {
    "seed": {"order": "depth"},
    "paf": {"order": "paf"},
    "seed_guided": {"order": "depth", "guide_m": 0.3},
    "paf_guided": {"order": "paf", "guide_m": 0.3},
}


def association_options(preset: str) -> dict:
    """The :func:`associate` keyword arguments of a named preset of :data:`ASSOCIATION_PRESETS`."""
    if preset not in ASSOCIATION_PRESETS:
        raise ValueError(f"association: expected one of {sorted(ASSOCIATION_PRESETS)}, got {preset!r}")
    return dict(ASSOCIATION_PRESETS[preset])


def _check_maps(hm, pf, lm, N: int, order: str, guide_m, bridge_px, readout: int) -> None:
    if hm.shape[0] != N or lm.shape[0] != 3 * N or hm.shape[1:] != lm.shape[1:] or pf.shape[1:] != hm.shape[1:]:
        raise ValueError(f"associate: expected heatmaps ({N}, h, w), pafs (2L, h, w), locmaps ({3 * N}, h, w) of one "
                         f"size; got {hm.shape}, {pf.shape}, {lm.shape}")
    if order not in ("depth", "paf"):
        raise ValueError(f"order: expected 'depth' (the seed's priority) or 'paf' (OpenPose's), got {order!r}")
    if guide_m is not None and not guide_m > 0:
        raise ValueError(f"guide_m: expected None or a positive distance (m), got {guide_m!r}")
    if bridge_px is not None and not (bridge_px > 0 and guide_m is not None):
        raise ValueError(f"bridge_px: expected None or a positive pixel radius (with guide_m), got {bridge_px!r}")
    if readout < 1 or readout % 2 == 0:
        raise ValueError(f"readout: expected an odd window size >= 1 (map pixels), got {readout!r}")


def associate(heatmaps: np.ndarray, pafs: np.ndarray, locmaps: np.ndarray, K: np.ndarray, stride: int = 8,
              alpha_d: float = 0.3, paf_min: float = 0.05, layout: str = "PANOPTIC15", order: str = "depth",
              refine: bool = True, min_frac: float = 0.8, length_prior: bool = True, guide_m: float | None = None,
              bridge_px: float | None = None, nms: int = 3, readout: int = 1) -> list[Person3D]:
    """Algorithm 1 on one frame's maps (``(N, h, w)``, ``(2 L, h, w)``, ``(3 N, h, w)``); see the module doc.

    Options beyond Algorithm 1 as written (its defaults keep it exact): ``guide_px`` (a pixel radius) gates
    every PAF link by the person's own location maps and bridges a joint whose chain is broken (module doc,
    step 4b); ``nms``: the peak search window (map pixels); ``readout``: the location maps' median over
    a ``readout x readout`` window at each read-out pixel (1: the nearest pixel)."""
    lay = get_layout(layout)
    N = lay.n_joints
    hm, pf, lm = (np.asarray(a, dtype=np.float64) for a in (heatmaps, pafs, locmaps))
    _check_maps(hm, pf, lm, N, order, guide_m, bridge_px, readout)
    K = np.asarray(K, dtype=np.float64)
    root = lay.index(ROOT)
    peaks = find_peaks(hm, alpha_d, stride, nms)
    if not len(peaks[root]):
        return []
    read = _reader(lm, stride, readout, N)
    people = [_person_at_root(x, y, s, read, root) for x, y, s in peaks[root]]  # lines 1-5, 8
    if order == "depth":
        people.sort(key=lambda q: q["zroot"])  # line 6: priority by root depth, near to far
    taken = [np.zeros(len(pk), dtype=bool) for pk in peaks]
    taken[root][:] = True
    limb_index = {(p, c): i for i, (p, c) in enumerate((p, c) for c, p in lay.bones)}
    limb_of = _limb_of(lay)
    for p, c in _chain(layout):  # lines 7-14: down the kinematic chain
        if not len(peaks[c]):
            continue
        li = limb_index[(p, c)]
        links = _paf_links(people, p, peaks[c], pf[2 * li:2 * li + 2], stride, hm.shape[1] * stride, paf_min,
                           min_frac, length_prior)
        if guide_m is not None:  # step 4b: the location maps vouch for each link; bridges after all links
            links = _gated(links, people, c, peaks[c], read, guide_m)
        _assign(links, people, c, peaks[c], taken[c], order)
        if guide_m is not None and bridge_px is not None:
            _assign(_bridges(people, c, peaks[c], K, read, guide_m, bridge_px), people, c, peaks[c], taken[c], order)
        if guide_m is not None:
            _update_guide(people, c, limb_of.get(c), read)
    Kinv = np.linalg.inv(K)
    return [_read_out(q, read, lay, refine, Kinv) for q in people]


def _reader(lm: np.ndarray, stride: int, readout: int, N: int):
    """``read(x, y) -> (N, 3)``: the location maps at an image point (nearest pixel, or a window's median)."""
    if readout == 1:
        return lambda x, y: _sample(lm, x, y, stride).reshape(N, 3)
    r = readout // 2
    h, w = lm.shape[1:]

    def read(x, y):
        ix = min(max(int(round((x + 0.5) / stride - 0.5)), 0), w - 1)
        iy = min(max(int(round((y + 0.5) / stride - 0.5)), 0), h - 1)
        win = lm[:, max(iy - r, 0):iy + r + 1, max(ix - r, 0):ix + r + 1]
        return np.median(win.reshape(len(win), -1), axis=1).reshape(N, 3)
    return read


def _person_at_root(x: float, y: float, s: float, read, root: int) -> dict:
    """A person found at a root peak: the base pose read there (Algorithm 1, line 8), its root depth (line 4)."""
    base = read(x, y)
    N = len(base)
    q = {"j2": np.full((N, 2), np.nan), "conf": np.zeros(N), "j3": base.copy(), "guide": base.copy(),
         "zroot": base[root, 2]}
    q["j2"][root], q["conf"][root] = (x, y), s
    return q


def _paf_links(people, p: int, peaks_c, paf_xy, stride: int, H_img: int, paf_min: float, min_frac: float,
               length_prior: bool) -> list[tuple[float, int, int]]:
    """Candidate connections ``(score, person, peak)`` of one limb that pass OpenPose's two tests."""
    have = [qi for qi, q in enumerate(people) if q["conf"][p] > 0]
    if not have:
        return []
    V, dist = paf_samples(paf_xy, np.array([people[qi]["j2"][p] for qi in have]), peaks_c[:, :2], stride)
    S = V.mean(axis=-1)
    if length_prior:  # OpenPose: long connections pay min(0.5 H / |d| - 1, 0)
        S = S + np.minimum(0.5 * H_img / np.maximum(dist, 1e-9) - 1.0, 0.0)
    ok = (S > paf_min) & (dist > 1e-9) & ((V > paf_min).mean(axis=-1) >= min_frac)
    ai, ks = np.nonzero(ok)
    return list(zip(S[ai, ks].tolist(), np.asarray(have)[ai].tolist(), ks.tolist()))


def _assign(cands, people, c: int, peaks_c, taken_c, order: str) -> None:
    """Give joint ``c`` its peaks: in priority order each person its best free candidate (``depth``), or
    every candidate by score over all people (``paf``, OpenPose). A person that already has ``c`` is skipped."""
    if order == "depth":  # nearer people choose first, each its best free peak
        for qi in range(len(people)):
            if people[qi]["conf"][c] > 0:
                continue
            for _score, _, k in sorted((t for t in cands if t[1] == qi), reverse=True):
                if not taken_c[k]:
                    _give(people[qi], c, peaks_c[k], taken_c, k)
                    break
        return
    for _score, qi, k in sorted(cands, reverse=True):  # OpenPose: all connections of this limb by PAF score
        if people[qi]["conf"][c] > 0 or taken_c[k]:
            continue
        _give(people[qi], c, peaks_c[k], taken_c, k)


def _give(q: dict, c: int, peak, taken_c, k: int) -> None:
    taken_c[k] = True
    q["j2"][c], q["conf"][c] = peak[:2], peak[2]


def _expected_px(q: dict, c: int, K: np.ndarray) -> np.ndarray:
    """Where the person's own location maps put joint ``c`` in the image (pixels; NaN behind the camera)."""
    X = q["guide"][c]
    if not X[2] > 1e-6:
        return np.full(2, np.nan)
    u = K @ X
    return u[:2] / u[2]


def _gap_m(q: dict, c: int, peaks_c, ks, read) -> np.ndarray:
    """3D distance between joint ``c`` as the location maps read it at each peak ``ks`` and where the person's
    own maps (base pose or limb read-out) put it: whose joint a peak is, by the maps written there."""
    return np.array([np.linalg.norm(read(*peaks_c[k, :2])[c] - q["guide"][c]) for k in ks])


def _gated(links, people, c: int, peaks_c, read, guide_m: float):
    """The PAF links whose peak reads (location maps) within ``guide_m`` of the person's own estimate of ``c``."""
    return [t for t in links if _gap_m(people[t[1]], c, peaks_c, [t[2]], read)[0] <= guide_m]


def _bridges(people, c: int, peaks_c, K: np.ndarray, read, guide_m: float, bridge_px: float):
    """For people still without ``c`` (a hidden parent breaks the chain): the peaks within ``bridge_px`` of the
    expected pixel that pass the ``guide_m`` test, scored ``-1 - gap / guide_m`` (below every PAF link)."""
    out = []
    for qi, q in enumerate(people):
        if q["conf"][c] > 0:
            continue
        near = np.flatnonzero(np.linalg.norm(peaks_c[:, :2] - _expected_px(q, c, K), axis=1) <= bridge_px)
        gap = _gap_m(q, c, peaks_c, near, read)
        out += [(-1.0 - float(g) / guide_m, qi, int(k)) for g, k in zip(gap, near) if g <= guide_m]
    return out


def _limb_of(lay) -> dict[int, list[int]]:
    """Joint -> the joints of its limb (arms and legs of PANOPTIC15, root side first)."""
    if lay.name != "PANOPTIC15":
        return {}
    out = {}
    for limb in LIMBS_PANOPTIC15:
        idx = [lay.index(n) for n in limb]
        for j in idx:
            out[j] = idx
    return out


def _update_guide(people, c: int, limb, read) -> None:
    """After joint ``c`` is given: a limb's first detected joint re-reads the limb's guide (redundancy)."""
    for q in people:
        if q["conf"][c] > 0 and limb is not None and c == next(j for j in limb if q["conf"][j] > 0):
            q["guide"][limb] = read(*q["j2"][c])[limb]


def _read_out(q: dict, read, lay, refine: bool, Kinv: np.ndarray) -> Person3D:
    """The person's 3D joints: base pose, limbs re-read at their first detected joint (line 11), other
    detected joints at their own pixel, then Eq. 7 for the detected joints (line 13)."""
    det = q["conf"] > 0
    j3 = q["j3"]
    for limb in LIMBS_PANOPTIC15 if lay.name == "PANOPTIC15" else ():
        idx = [lay.index(n) for n in limb]
        first = next((j for j in idx if det[j]), None)
        if first is not None:  # line 11: the limb re-read at its first detected joint
            j3[idx] = read(*q["j2"][first])[idx]
    grouped = {lay.index(n) for limb in LIMBS_PANOPTIC15 for n in limb} | {lay.index(ROOT)}
    for j in np.flatnonzero(det):
        if j not in grouped:
            j3[j] = read(*q["j2"][j])[j]
    if refine:  # line 13, Eq. 7: [X, Y, Z] = Z K^-1 [x, y, 1] for the detected joints
        for j in np.flatnonzero(det):
            Z = j3[j, 2]
            if Z > 0:
                j3[j] = Z * (Kinv @ np.array([q["j2"][j, 0], q["j2"][j, 1], 1.0]))
    return Person3D(q["j2"], q["conf"], j3, det, float(q["zroot"]))
