"""Algorithm 1's priority (seed 002 §3.3.3) and the location-map guided variants on constructed maps: two
people with known depths and PAF links whose winner the algorithm's definition fixes; and the bench of
issue 17 item 4 on a small scene set."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pandas as pd
import pytest

from hriml.bench import pose3d_association as pa
from hriml.data.pose3d_targets import encode_targets
from hriml.data.scenes import make_scene_sequence, render
from hriml.models.pose3d import limbs_of
from hriml.perception.pose3d_inference import (
    ASSOCIATION_PRESETS,
    _chain,
    associate,
    association_options,
    find_peaks,
    paf_samples,
)
from hriml.skeleton import get_layout

H, W, S = 32, 64, 8  # map size and stride
K = np.array([[200.0, 0, 255.5], [0, 200.0, 127.5], [0, 0, 1]])
NECK, NOSE, L_SHOULDER, L_ELBOW = 0, 1, 3, 4
_LAYOUT = get_layout("PANOPTIC15")


def _img(m):  # map pixel -> image pixel
    return (np.asarray(m, dtype=float) + 0.5) * S - 0.5


def _maps():
    return np.zeros((15, H, W)), np.zeros((28, H, W)), np.zeros((45, H, W))


def _peak(hm, j, mx, my):
    ys, xs = np.mgrid[0:H, 0:W]
    hm[j] = np.maximum(hm[j], np.exp(-((xs - mx) ** 2 + (ys - my) ** 2) / 2.0))


def _paf(pf, limb, a, b, strength=1.0):
    """The limb's PAF on the map pixels of the segment a -> b (map coordinates)."""
    li = limbs_of().index(limb)
    a, b = np.asarray(a, float), np.asarray(b, float)
    u = (b - a) / np.linalg.norm(b - a)
    for t in np.linspace(0, 1, 50):
        x, y = np.rint(a + t * (b - a)).astype(int)
        pf[2 * li, y, x], pf[2 * li + 1, y, x] = strength * u


def _write(lm, mx, my, joints: dict):
    """Location maps at map pixel (mx, my): joint -> its 3D position (camera frame, m)."""
    for j, X in joints.items():
        lm[3 * j:3 * j + 3, my, mx] = X


def _at(mx, my, Z):
    """The 3D point at depth Z that projects to map pixel (mx, my)."""
    return Z * np.linalg.inv(K) @ np.array([*_img([mx, my]), 1.0])


def _contested():
    """Two necks, A at map (10, 20) 2 m deep, B at (20, 20) 4 m deep, and one nose peak at (15, 14) that both
    reach with a valid PAF link; B's link is the stronger (PAF 1.0 against A's 0.6). The nose is B's: the
    location maps at the nose pixel and B's base pose put it there at 4 m; A's base pose puts A's nose
    elsewhere (A's own nose hidden: no peak)."""
    hm, pf, lm = _maps()
    _peak(hm, NECK, 10, 20)
    _peak(hm, NECK, 20, 20)
    _peak(hm, NOSE, 15, 14)
    _paf(pf, (NECK, NOSE), (10, 20), (15, 14), 0.6)
    _paf(pf, (NECK, NOSE), (20, 20), (15, 14), 1.0)
    _write(lm, 10, 20, {NECK: _at(10, 20, 2.0), NOSE: _at(10, 17, 2.0)})
    _write(lm, 20, 20, {NECK: _at(20, 20, 4.0), NOSE: _at(15, 14, 4.0)})
    _write(lm, 15, 14, {NOSE: _at(15, 14, 4.0)})
    return hm, pf, lm


def _nose_owner(people):
    return [round(p.root_depth) for p in people if p.detected[NOSE]]


def test_depth_priority_gives_a_contested_peak_to_the_nearer_person():
    hm, pf, lm = _contested()
    people = associate(hm, pf, lm, K, **association_options("seed"))
    assert [round(p.root_depth) for p in people] == [2, 4]  # line 6: near to far
    assert _nose_owner(people) == [2]  # the nearer person chooses first (Algorithm 1's priority)
    assert _nose_owner(associate(hm, pf, lm, K, **association_options("paf"))) == [4]  # the stronger link wins


def test_the_location_map_gate_gives_the_peak_to_the_person_whose_maps_it_matches():
    hm, pf, lm = _contested()
    for preset in ("seed_guided", "paf_guided"):
        people = associate(hm, pf, lm, K, **association_options(preset))
        assert _nose_owner(people) == [4], preset  # the maps at the peak say 4 m: B's nose, A's is elsewhere
    # a wide tolerance lets the nearer person take it again
    assert _nose_owner(associate(hm, pf, lm, K, order="depth", guide_m=5.0)) == [2]


def test_a_bridge_links_a_visible_joint_whose_parent_is_hidden():
    hm, pf, lm = _maps()
    _peak(hm, NECK, 10, 10)
    _peak(hm, L_ELBOW, 14, 16)  # the shoulder is hidden: no peak, so no PAF chain to the elbow
    elbow = _at(11, 16, 3.0)  # where the maps put the elbow: 3 map pixels (24 px) left of its peak
    _write(lm, 10, 10, {NECK: _at(10, 10, 3.0), L_SHOULDER: _at(12, 11, 3.0), L_ELBOW: elbow})
    _write(lm, 14, 16, {L_SHOULDER: _at(12, 11, 3.0), L_ELBOW: elbow})
    assert not associate(hm, pf, lm, K)[0].detected[L_ELBOW]  # Algorithm 1: the chain stops at the shoulder
    assert not associate(hm, pf, lm, K, guide_m=0.3, bridge_px=16.0)[0].detected[L_ELBOW]  # 24 px > 16 px
    (p,) = associate(hm, pf, lm, K, guide_m=0.3, bridge_px=48.0)
    assert p.detected[L_ELBOW] and not p.detected[L_SHOULDER]
    np.testing.assert_allclose(p.joints_3d[L_ELBOW], _at(14, 16, 3.0), atol=1e-9)  # Eq. 7 at the peak, Z = 3 m
    _write(lm, 14, 16, {L_ELBOW: elbow + [0.0, 0.0, 1.0]})  # the maps at the peak say 1 m further: not A's
    assert not associate(hm, pf, lm, K, guide_m=0.3, bridge_px=48.0)[0].detected[L_ELBOW]


def test_peak_window_and_readout_window():
    hm = np.zeros((1, H, W))
    ys, xs = np.mgrid[0:H, 0:W]
    for x0, a in ((10, 1.0), (12, 0.8)):  # two maxima two map pixels apart
        hm[0] = np.maximum(hm[0], a * np.exp(-((xs - x0) ** 2 + (ys - 8) ** 2) / (2 * 0.6**2)))
    assert len(find_peaks(hm, 0.3, S, nms=3)[0]) == 2 and len(find_peaks(hm, 0.3, S, nms=5)[0]) == 1
    h2, pf, lm = _maps()
    _peak(h2, NECK, 10, 10)
    lm[2, 9:12, 9:12] = 3.0  # the neck's z: 3 m around the peak, one outlier at the peak pixel itself
    lm[2, 10, 10] = 9.0
    assert associate(h2, pf, lm, K)[0].root_depth == 9.0
    assert associate(h2, pf, lm, K, readout=3)[0].root_depth == 3.0  # the window's median


def test_presets_and_bad_options():
    assert association_options("seed") == {"order": "depth"} and association_options("paf") == {"order": "paf"}
    assert set(ASSOCIATION_PRESETS) >= {"seed", "paf", "seed_guided", "paf_guided"}
    hm, pf, lm = _contested()
    with pytest.raises(ValueError, match="association"):
        association_options("nearest")
    for kw, what in (({"readout": 2}, "readout"), ({"nms": 4}, "nms"), ({"guide_m": 0.0}, "guide_m"),
                     ({"bridge_px": 10.0}, "bridge_px")):
        with pytest.raises(ValueError, match=what):
            associate(hm, pf, lm, K, **kw)


def test_occluders_counts_who_hides_each_hidden_joint():
    pid = np.full((20, 40), -1, dtype=np.int16)
    pid[5, 5], pid[5, 30], pid[6, 30] = 0, 0, 0  # person 0's body at the three hidden joints' pixels
    j2 = np.full((2, 15, 2), np.nan, dtype=np.float32)
    j2[0, 5], j2[1, 3], j2[1, 4] = (5, 5), (30, 5), (30, 6)
    vis = np.zeros((2, 15), dtype=bool)
    vis[0], vis[1] = True, True
    vis[0, 5], vis[1, 3], vis[1, 4] = False, False, False
    j3 = np.zeros((2, 15, 3))
    j3[0, :, 2], j3[1, :, 2] = 2.0, 4.0
    ds = SimpleNamespace(frames=[{"person_id": pid, "joints_2d": j2, "visible": vis, "joints_3d": j3}])
    t = pa.occluders(ds).set_index("quantity")["value"]
    assert t["hidden joints hidden by: own body"] == pytest.approx(100 / 3)
    assert t["hidden joints hidden by: another person"] == pytest.approx(200 / 3)
    assert t["occlusion of the nearest person (multi-person frames)"] == pytest.approx(100 / 15)
    assert t["occlusion of the other people"] == pytest.approx(200 / 15)


def test_bench_on_ground_truth_maps_recovers_unoccluded_people(tmp_path):
    assert pa.main(["--seeds", "0", "--scenes", "1", "--out", str(tmp_path)]) == 0
    for stem in ("association_gt_maps", "association_gt_errors", "association_gt_lost_joints", "association_occluders",
                 "association_hidden_drawn", "association_sweep",
                 "association_order_gap"):
        assert (tmp_path / f"{stem}.csv").is_file() and (tmp_path / f"{stem}.md").is_file()
    t = pd.read_csv(tmp_path / "association_gt_maps.csv")
    one = t[t["occlusion"] == "all"]  # scene 0 has one person: nobody else to confuse the decoding with
    assert len(one) == len(pa.VARIANTS) and (one["detected_pct"] == 100).all()
    assert (one["mpjpe_mm"] < 5.0).all()  # decoding the targets of one person: near exact


def _person_major(hm, pf, lm, K, stride=8, alpha_d=0.3, paf_min=0.05, min_frac=0.8):
    """Algorithm 1 read literally: person by person in priority order (line 1, 6), each taking down the chain
    (lines 7-11) the free peak of its best valid PAF link; returns each person's 2D joints, near to far."""
    peaks = find_peaks(hm, alpha_d, stride)
    bones = [(p, c) for c, p in _LAYOUT.bones]
    def z_at(x, y):  # the neck's depth at the root pixel (line 4)
        return lm[3 * NECK + 2, int(round((y + 0.5) / stride - 0.5)), int(round((x + 0.5) / stride - 0.5))]

    roots = sorted(((z_at(x, y), (x, y)) for x, y, _ in peaks[NECK]), key=lambda t: t[0])  # line 6
    taken = [np.zeros(len(pk), bool) for pk in peaks]
    out = []
    for _z, root in roots:
        j2 = np.full((15, 2), np.nan)
        j2[NECK] = root
        for p, c in _chain("PANOPTIC15"):
            if np.isnan(j2[p, 0]) or not len(peaks[c]):
                continue
            li = bones.index((p, c))
            V, d = paf_samples(pf[2 * li:2 * li + 2], j2[p][None], peaks[c][:, :2], stride)
            S = V.mean(-1)[0] + np.minimum(0.5 * hm.shape[1] * stride / np.maximum(d[0], 1e-9) - 1, 0)
            ok = (S > paf_min) & (d[0] > 1e-9) & ((V[0] > paf_min).mean(-1) >= min_frac) & ~taken[c]
            if ok.any():
                k = int(np.flatnonzero(ok)[np.argmax(S[ok])])
                taken[c][k] = True
                j2[c] = peaks[c][k, :2]
        out.append(j2)
    return out


def test_the_seed_preset_equals_algorithm_1_read_person_by_person():
    """The code runs limb by limb over all people; Algorithm 1 reads person by person. Each joint type has one
    parent limb, so a nearer person has chosen every joint before a farther one: both give the same people."""
    rng = np.random.default_rng(3)
    for seed in range(3):
        sc = make_scene_sequence(4, 1.0, fps=10, seed=40 + seed)
        r = render(sc, 0)
        t = encode_targets(r["joints_2d"], r["joints_3d"], r["visible"], limbs_of(), (32, 57))
        for noise in (0.0, 0.3):  # the noisy maps give links that compete
            hm = t["heatmaps"] + noise * rng.random(t["heatmaps"].shape)
            pf = t["pafs"] + noise * rng.standard_normal(t["pafs"].shape)
            got = [p.joints_2d for p in associate(hm, pf, t["locmaps"], sc.camera.intrinsics.K)]
            want = _person_major(hm, pf, t["locmaps"], sc.camera.intrinsics.K)
            assert len(got) == len(want) > 0
            for a, b in zip(got, want):
                np.testing.assert_array_equal(a, b)


def test_joint_classes_split_wrong_and_missing_links_by_the_own_joints_visibility():
    true = np.zeros((5, 2))
    q = SimpleNamespace(detected=np.array([True, True, True, False, False]),
                        joints_2d=np.array([[5.0, 0.0], [7.0, 0.0], [0.0, 7.0], [0.0, 0.0], [0.0, 0.0]]))
    vis = np.array([True, True, False, True, False])
    # within 6 px of its own position: right; farther: wrong (visible / hidden); undetected: not linked
    assert pa._joint_classes(q, true, vis).tolist() == [0, 1, 2, 3, 4]
    assert len(pa._CLASSES) == 5 and pa._CLASSES[0] == "linked right"
