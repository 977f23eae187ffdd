"""ASF/AMC reader (``hriml.data.asf_amc``) and the ``cmu`` data source.

- Closed form: hand-written ASF/AMC files with known angles give known positions (bone axes, dof order,
  root order, units, degrees/radians, the world frame).
- Cross-format: the same CMU trial read from ASF/AMC and from the CC_Base BVH conversion agrees in joint
  angles frame by frame and, after one global rotation, in limb directions (``../shared/data/cmu/README.md``).
  The BVH is at 60 FPS: its frame ``k`` is AMC frame ``2k + 1`` (0-based; the offset that agrees best, 0.47
  vs 0.56 degrees median elbow error for ``2k``). The CC_Base rig has the avatar's bone lengths and spine, so
  the torso axis (pelvis-chest) and the shoulder line differ by a few degrees; limb *angles* do not.
  Tolerances (medians over frames): elbow flexion 1 degree (measured 0.40-0.48 on 03_01, 03_02, 01_08, 01_14
  and the trimmed 03_01; correlation 1.000), upper arm vs torso axis 4 degrees (measured 1.4-3.2), upper arm
  vs shoulder line 3 degrees (0.9-2.2), directions of the eight arm and leg segments after one best-fit
  rotation per file 2 degrees (0.46-0.80).
- Bad input: one ``ValueError`` naming the file.
- ``data=cmu``: the datamodule on the trimmed copies in ``tests/data``.
"""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest
import torch
from omegaconf import OmegaConf
from scipy.spatial.transform import Rotation

from hriml.data.asf_amc import (
    CMU_ASF,
    asf_forward_kinematics,
    cmu_trial_name,
    load_amc,
    load_asf,
    load_asf_amc,
    load_cmu_folder,
)
from hriml.data.bvh import load_bvh
from hriml.data.datamodule import ForecastDataModule, load_sources
from hriml.data.joint_maps import make_joint_map
from hriml.skeleton import INHARD17

DATA = Path(__file__).parent / "data"
ASF_03 = DATA / "cmu_asfamc" / "03.asf"
AMC_03_01 = DATA / "cmu_asfamc" / "03_01.amc"
BVH_003_01 = DATA / "cmu_cc_003_01.bvh"
SHARED_CMU = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "cmu"
CONF = Path(__file__).resolve().parents[1] / "src" / "hriml" / "conf" / "data" / "cmu.yaml"
INCH = 0.0254

ELBOW_TOL_DEG = 1.0
ARM_TORSO_TOL_DEG = 4.0
ARM_SHOULDER_LINE_TOL_DEG = 3.0
LIMB_DIRECTION_TOL_DEG = 2.0


# --------------------------------------------------------------------------------------------------
# Hand-written files
# --------------------------------------------------------------------------------------------------


def _asf(bones: str, units: str = "  mass 1.0\n  length 1.0\n  angle deg\n",
         hierarchy: str = "root upper\n upper lower",
         root: str = "   order TX TY TZ RX RY RZ\n   axis XYZ\n   position 0 0 0\n   orientation 0 0 0\n") -> str:
    return (
        "# hand-written\n:version 1.10\n:name TEST\n:units\n" + units + ":documentation\n  two bones\n:root\n" + root
        + ":bonedata\n" + bones + ":hierarchy\n  begin\n    " + hierarchy + "\n  end\n"
    )


def _bone(i: int, name: str, direction: str, length: float, axis: str = "0 0 0 XYZ", dof: str = "rz") -> str:
    dof_line = f"    dof {dof}\n" if dof else ""
    return (f"  begin\n     id {i}\n     name {name}\n     direction {direction}\n     length {length}\n"
            f"     axis {axis}\n{dof_line}  end\n")


TWO_BONES = _bone(1, "upper", "1 0 0", 10.0) + _bone(2, "lower", "1 0 0", 5.0)


def _amc(frames: list[dict[str, str]], header: str = ":FULLY-SPECIFIED\n:DEGREES\n") -> str:
    out = "#!OML:ASF test.asf\n" + header
    for k, frame in enumerate(frames, start=1):
        out += f"{k}\n" + "".join(f"{b} {v}\n" for b, v in frame.items())
    return out


def _write(tmp_path: Path, name: str, text: str) -> Path:
    p = tmp_path / name
    p.write_text(text)
    return p


@pytest.fixture
def two_bone(tmp_path):
    asf = _write(tmp_path, "t.asf", _asf(TWO_BONES))
    amc = _write(tmp_path, "t_01.amc", _amc([
        {"root": "0 0 0 0 0 0", "upper": "90", "lower": "0"},
        {"root": "0 0 0 0 0 0", "upper": "0", "lower": "90"},
        {"root": "1 2 3 0 0 0", "upper": "90", "lower": "-90"},
    ]))
    return asf, amc


def test_two_bones_known_angles_give_known_positions(two_bone):
    asf, amc = two_bone
    skel = load_asf(asf)
    assert skel.order == ("upper", "lower") and skel.parents == {"upper": "root", "lower": "upper"}
    assert skel.bones["upper"].dof == ("rz",) and skel.scale_m == pytest.approx(INCH)
    ends = asf_forward_kinematics(skel, load_amc(amc, skel), ["root", "upper", "lower"])
    expected = np.array([
        [[0, 0, 0], [0, 10, 0], [0, 15, 0]],  # upper +90 about z: up; lower straight on
        [[0, 0, 0], [10, 0, 0], [10, 5, 0]],  # lower +90 about z relative to upper
        [[1, 2, 3], [1, 12, 3], [6, 12, 3]],  # root moved; upper up, lower bent back to +x
    ], dtype=float)
    np.testing.assert_allclose(ends, expected, atol=1e-9)


def test_world_frame_and_metres(two_bone):
    asf, amc = two_bone
    jm = make_joint_map({"neck": "root", "head": "upper", "r_shoulder": "root", "r_elbow": "upper",
                         "r_wrist": "lower", "l_shoulder": None, "l_elbow": None, "l_wrist": None}, scale=1.0)
    seq = load_asf_amc(asf, amc, layout="UPPER8", joint_map=jm, check_units=False)
    assert seq.poses.dtype == np.float32 and seq.fps == 120.0
    assert seq.meta["trial"] == "t_01" and seq.subject == ""  # no <subject>_<trial> numbers: the stem
    # ASF y up -> world z up: (x, y, z) -> (x, -z, y); units: 1 inch
    np.testing.assert_allclose(seq.poses[0, 1], np.array([0, 0, 10]) * INCH, atol=1e-6)
    np.testing.assert_allclose(seq.poses[2, 4], np.array([6, -3, 12]) * INCH, atol=1e-6)
    assert np.isnan(seq.poses[:, 5:]).all() and (seq.confidence[:, 5:] == 0).all()


def test_bone_axis_is_applied_as_c_m_c_inverse(tmp_path):
    # local x axis turned by 90 degrees about z is global y: rx = 90 turns about global y
    asf = _write(tmp_path, "a.asf", _asf(_bone(1, "b", "1 0 0", 1.0, axis="0 0 90 XYZ", dof="rx"), hierarchy="root b"))
    amc = _write(tmp_path, "a_01.amc", _amc([{"root": "0 0 0 0 0 0", "b": "90"}]))
    end = asf_forward_kinematics(load_asf(asf), load_amc(amc, load_asf(asf)), ["b"])[0, 0]
    np.testing.assert_allclose(end, [0, 0, -1], atol=1e-9)


def test_dof_rotations_apply_in_dof_order(tmp_path):
    # dof "rx rz" with 90, 90 on direction +y: rx first -> +z, then rz keeps +z (rz first would give -x)
    asf = _write(tmp_path, "d.asf", _asf(_bone(1, "b", "0 1 0", 2.0, dof="rx rz"), hierarchy="root b"))
    amc = _write(tmp_path, "d_01.amc", _amc([{"root": "0 0 0 0 0 0", "b": "90 90"}]))
    skel = load_asf(asf)
    np.testing.assert_allclose(asf_forward_kinematics(skel, load_amc(amc, skel), ["b"])[0, 0], [0, 0, 2], atol=1e-9)


def test_root_order_and_orientation(tmp_path):
    root = "   order RY TX TY TZ\n   axis XYZ\n   position 0 0 0\n   orientation 0 0 0\n"
    asf = _write(tmp_path, "r.asf", _asf(_bone(1, "b", "1 0 0", 4.0, dof=""), hierarchy="root b", root=root))
    amc = _write(tmp_path, "r_01.amc", _amc([{"root": "90 1 2 3"}]))
    skel = load_asf(asf)
    np.testing.assert_allclose(asf_forward_kinematics(skel, load_amc(amc, skel), ["root", "b"])[0],
                               [[1, 2, 3], [1, 2, -1]], atol=1e-9)


def test_units_radians_and_length(tmp_path):
    units = "  mass 1.0\n  length 0.45\n  angle rad\n"
    bones = _bone(1, "upper", "1 0 0", 10.0, axis=f"0 0 {np.pi / 2} XYZ", dof="rx") + _bone(2, "lower", "1 0 0", 5.0)
    asf = _write(tmp_path, "u.asf", _asf(bones, units=units))
    amc = _write(tmp_path, "u_01.amc", _amc([{"root": "0 0 0 0 0 0", "upper": f"{np.pi / 2}", "lower": "0"}],
                                            header=":FULLY-SPECIFIED\n:RADIANS\n"))
    skel = load_asf(asf)
    assert skel.scale_m == pytest.approx(0.0254 / 0.45) and skel.bones["upper"].axis[2] == pytest.approx(90.0)
    motion = load_amc(amc, skel)
    assert motion.values["upper"][0, 0] == pytest.approx(90.0)
    np.testing.assert_allclose(asf_forward_kinematics(skel, motion, ["upper"])[0, 0], [0, 0, -10], atol=1e-9)
    # an AMC without :DEGREES/:RADIANS uses the ASF's angle unit
    amc2 = _write(tmp_path, "u_02.amc", _amc([{"root": "0 0 0 0 0 0", "upper": f"{np.pi / 2}", "lower": "0"}],
                                             header=":FULLY-SPECIFIED\n"))
    assert load_amc(amc2, skel).values["upper"][0, 0] == pytest.approx(90.0)


def test_cmu_units_give_metres():
    skel = load_asf(ASF_03)
    assert skel.scale_m == pytest.approx(0.0254 / 0.45)
    seq = load_asf_amc(ASF_03, AMC_03_01, layout="INHARD17")
    i = INHARD17.index
    thigh = np.linalg.norm(seq.poses[:, i("l_hip")] - seq.poses[:, i("l_knee")], axis=-1)
    np.testing.assert_allclose(thigh, 7.16147 * 0.0254 / 0.45, rtol=1e-5)  # lfemur length 7.16147 units
    assert seq.poses[:, :, 2].max() - seq.poses[:, :, 2].min() > 1.0  # z is up: head well above ankles
    assert (seq.poses[:, i("head"), 2] > seq.poses[:, i("pelvis"), 2] + 0.4).all()
    assert seq.subject == "03" and seq.meta["trial"] == "03_01" and seq.meta["source"] == str(AMC_03_01)
    assert len(seq) == 240 and seq.fps == 120.0


def test_fps_out_resamples():
    seq = load_asf_amc(ASF_03, AMC_03_01, fps_out=15)
    assert seq.fps == 15 and len(seq) == 30 and seq.layout == "UPPER8"


def test_cmu_trial_names():
    assert cmu_trial_name("a/03_01.amc") == ("03", "03_01")
    assert cmu_trial_name("cmu_cc_007_12.bvh") == ("07", "07_12")
    assert cmu_trial_name("walk.amc") == ("", "walk")


# --------------------------------------------------------------------------------------------------
# Cross-format: ASF/AMC vs the CC_Base BVH of the same trial
# --------------------------------------------------------------------------------------------------


def _angle(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    cos = (a * b).sum(-1) / np.linalg.norm(a, axis=-1) / np.linalg.norm(b, axis=-1)
    return np.degrees(np.arccos(np.clip(cos, -1, 1)))


def _joint_angles(p: np.ndarray) -> dict[str, np.ndarray]:
    j = {n: p[:, INHARD17.index(n)] for n in INHARD17.joints}
    out = {}
    for s, o in (("r", "l"), ("l", "r")):
        upper = j[f"{s}_elbow"] - j[f"{s}_shoulder"]
        out[f"{s}_elbow"] = _angle(j[f"{s}_shoulder"] - j[f"{s}_elbow"], j[f"{s}_wrist"] - j[f"{s}_elbow"])
        out[f"{s}_arm_torso"] = _angle(upper, j["pelvis"] - j["chest"])
        out[f"{s}_arm_shoulder_line"] = _angle(upper, j[f"{s}_shoulder"] - j[f"{o}_shoulder"])
    return out


LIMBS = [(f"{s}_{a}", f"{s}_{b}") for s in "rl"
         for a, b in (("shoulder", "elbow"), ("elbow", "wrist"), ("hip", "knee"), ("knee", "ankle"))]


def _limb_directions(p: np.ndarray) -> np.ndarray:
    d = np.concatenate([p[:, INHARD17.index(b)] - p[:, INHARD17.index(a)] for a, b in LIMBS])
    return d / np.linalg.norm(d, axis=1, keepdims=True)


def cross_format(asf: Path, amc: Path, bvh: Path) -> dict[str, float]:
    """Median absolute differences (degrees) between the ASF/AMC and BVH reading of one trial."""
    a = load_asf_amc(asf, amc, layout="INHARD17")
    b = load_bvh(bvh, joint_map="cc_base", layout="INHARD17")
    assert a.fps == 120 and b.fps == 60
    A = a.poses[1::2]
    n = min(len(A), len(b))
    A, B = A[:n].astype(np.float64), b.poses[:n].astype(np.float64)
    fa, fb = _joint_angles(A), _joint_angles(B)
    out = {k: float(np.median(np.abs(fa[k] - fb[k]))) for k in fa}
    out["elbow_corr"] = min(float(np.corrcoef(fa[k], fb[k])[0, 1]) for k in ("r_elbow", "l_elbow"))
    da, db = _limb_directions(A), _limb_directions(B)
    rot, _ = Rotation.align_vectors(db, da)
    out["limb_directions"] = float(np.median(_angle(rot.apply(da), db)))
    return out


def _check_agreement(m: dict[str, float]) -> None:
    for s in "rl":
        assert m[f"{s}_elbow"] < ELBOW_TOL_DEG, m
        assert m[f"{s}_arm_torso"] < ARM_TORSO_TOL_DEG, m
        assert m[f"{s}_arm_shoulder_line"] < ARM_SHOULDER_LINE_TOL_DEG, m
    assert m["elbow_corr"] > 0.99, m
    assert m["limb_directions"] < LIMB_DIRECTION_TOL_DEG, m


def test_cross_format_on_trimmed_copies():
    """03_01: AMC frames 0-239 (2 s) and BVH frames 0-89 (1.5 s) in tests/data."""
    _check_agreement(cross_format(ASF_03, AMC_03_01, BVH_003_01))


@pytest.mark.parametrize("trial", ["01_08", "01_14", "03_01", "03_02"])
def test_cross_format_on_the_shared_files(trial):
    subject = trial[:2]
    amc = SHARED_CMU / "asfamc" / subject / f"{trial}.amc"
    bvh = SHARED_CMU / "bvh_cc_base" / f"cmu_cc_0{trial}.bvh"
    if not (amc.is_file() and bvh.is_file()):
        pytest.skip("needs ../shared/data/cmu (the project's reference data)")
    _check_agreement(cross_format(amc.parent / f"{subject}.asf", amc, bvh))


def test_same_joints_as_the_cmu_bvh_map():
    # CMU's BVH joints start the bones whose ends the ASF map names: LeftArm starts lhumerus (lclavicle's end)
    assert CMU_ASF.sources("l_shoulder") == ("lclavicle",) and CMU_ASF.sources("l_elbow") == ("lhumerus",)
    assert CMU_ASF.sources("neck") == ("lowerneck",) and CMU_ASF.sources("head") == ("upperneck",)
    assert all(CMU_ASF.sources(j) for j in INHARD17.joints)


# --------------------------------------------------------------------------------------------------
# Bad input: one ValueError naming the file
# --------------------------------------------------------------------------------------------------


def _raises_naming(path: Path, match: str, fn, *args, **kwargs) -> None:
    with pytest.raises(ValueError, match=match) as e:
        fn(*args, **kwargs)
    assert str(path) in str(e.value)


def test_amc_with_a_bone_the_asf_lacks(tmp_path, two_bone):
    asf, _ = two_bone
    amc = _write(tmp_path, "x_01.amc", _amc([{"root": "0 0 0 0 0 0", "upper": "1", "lower": "2", "thorax": "3"}]))
    _raises_naming(amc, "'thorax'.*do not match", load_amc, amc, asf)


def test_amc_with_a_wrong_number_of_dof_values(tmp_path, two_bone):
    asf, _ = two_bone
    amc = _write(tmp_path, "x_02.amc", _amc([{"root": "0 0 0 0 0 0", "upper": "1 2", "lower": "2"}]))
    _raises_naming(amc, "2 values.*1 dofs", load_amc, amc, asf)


def test_truncated_amc(tmp_path):
    text = AMC_03_01.read_text()
    lines = text.splitlines(keepends=True)
    k = lines.index("120\n")
    cut = _write(tmp_path, "03_01.amc", "".join(lines[: k + 3]))  # frame 120 stops after two bones
    _raises_naming(cut, "frame 120 .*no line for bone", load_asf_amc, ASF_03, cut)
    cut_mid_line = _write(tmp_path, "03_02.amc", text[: text.index("\n120\n") + 60])  # in a bone name
    _raises_naming(cut_mid_line, "truncated: its last line", load_asf_amc, ASF_03, cut_mid_line)
    cut_values = _write(tmp_path, "03_03.amc", text[: text.index("\n120\n") + 12])  # in root's values
    _raises_naming(cut_values, "truncated: its last line 'root", load_asf_amc, ASF_03, cut_values)


def test_amc_frames_must_count_up(tmp_path, two_bone):
    asf, _ = two_bone
    text = _amc([{"root": "0 0 0 0 0 0", "upper": "1", "lower": "2"}] * 2).replace("\n2\n", "\n5\n")
    amc = _write(tmp_path, "x_03.amc", text)
    _raises_naming(amc, "frame 5 follows frame 1", load_amc, amc, asf)


def test_amc_value_not_a_number(tmp_path, two_bone):
    asf, _ = two_bone
    amc = _write(tmp_path, "x_04.amc", _amc([{"root": "0 0 0 0 0 0", "upper": "abc", "lower": "2"}]))
    _raises_naming(amc, "not a number", load_amc, amc, asf)


@pytest.mark.parametrize("units, match", [
    ("  mass 1.0\n  length 0.45\n  angle grad\n", "unknown angle unit 'grad'"),
    ("  mass 1.0\n  length -1\n  angle deg\n", "length -1: expected a positive"),
    ("  mass 1.0\n  length 0.45\n  angle deg\n  time 2\n", "unknown :units entry 'time'"),
    ("  mass 1.0\n  angle deg\n", "must give length and angle"),
])
def test_asf_with_unknown_units(tmp_path, units, match):
    asf = _write(tmp_path, "bad.asf", _asf(TWO_BONES, units=units))
    _raises_naming(asf, match, load_asf, asf)


@pytest.mark.parametrize("section", ["units", "root", "bonedata", "hierarchy"])
def test_asf_missing_a_section(tmp_path, section):
    text = _asf(TWO_BONES)
    start = text.index(f":{section}")
    end = text.find("\n:", start + 1)
    asf = _write(tmp_path, "miss.asf", text[:start] + (text[end + 1:] if end >= 0 else ""))
    _raises_naming(asf, f"no :{section} section", load_asf, asf)


@pytest.mark.parametrize("edit, match", [
    (lambda t: t.replace("root upper", "root upper ghost"), "'ghost', which :bonedata does not define"),
    (lambda t: t.replace(" upper lower", ""), r"\['lower'\] are not attached"),
    (lambda t: t.replace("     length 5.0\n", ""), "'lower' has no 'length' line"),
    (lambda t: t.replace("dof rz", "dof tx"), "only rx ry rz"),
])
def test_asf_malformed_bones(tmp_path, edit, match):
    asf = _write(tmp_path, "m.asf", edit(_asf(TWO_BONES)))
    _raises_naming(asf, match, load_asf, asf)


def test_missing_files_and_wrong_units_scale(tmp_path):
    with pytest.raises(FileNotFoundError, match="ASF file not found"):
        load_asf(tmp_path / "none.asf")
    big = _write(tmp_path, "03.asf", ASF_03.read_text().replace("length 0.45", "length 0.0045"))
    _raises_naming(AMC_03_01, "arms are .* outside a human", load_asf_amc, big, AMC_03_01)


# --------------------------------------------------------------------------------------------------
# data=cmu
# --------------------------------------------------------------------------------------------------


@pytest.fixture
def cmu_folder(tmp_path):
    """A CMU-like folder from the trimmed copies: subject 03 with three 'trials' (copies of 03_01's first
    240 frames), the 003_01 BVH (same trial as an AMC: read once) and the same BVH as subject 07's trial 1."""
    root = tmp_path / "cmu"
    sub = root / "asfamc" / "03"
    sub.mkdir(parents=True)
    shutil.copy(ASF_03, sub / "03.asf")
    for t in ("01", "02", "03"):
        shutil.copy(AMC_03_01, sub / f"03_{t}.amc")
    bvh = root / "bvh_cc_base"
    bvh.mkdir()
    shutil.copy(BVH_003_01, bvh / "cmu_cc_003_01.bvh")
    shutil.copy(BVH_003_01, bvh / "cmu_cc_007_01.bvh")
    return root


def _cfg(root, **kw) -> dict:
    return dict(source="cmu", root=str(root), fps=15.0, layout="UPPER8", observed=None, **kw)


def test_cmu_folder_reads_each_trial_once(cmu_folder):
    seqs = load_cmu_folder(cmu_folder)
    assert [s.meta["trial"] for s in seqs] == ["03_01", "03_02", "03_03", "07_01"]
    assert [s.meta["format"] for s in seqs] == ["asf/amc"] * 3 + ["bvh"]
    assert seqs[-1].subject == "07" and seqs[-1].fps == 60
    assert [s.meta["trial"] for s in load_cmu_folder(cmu_folder, include_bvh=False)] == ["03_01", "03_02", "03_03"]


def test_cmu_split_by_trial_and_by_subject(cmu_folder):
    by_trial = load_sources(_cfg(cmu_folder, val_trials=["03_02"], test_trials=["3_3"]))
    assert {k: [s.meta["trial"] for s in v] for k, v in by_trial.items()} == {
        "train": ["03_01", "07_01"], "val": ["03_02"], "test": ["03_03"]}
    assert all(s.fps == 15 and s.layout == "UPPER8" for v in by_trial.values() for s in v)
    by_subject = load_sources(_cfg(cmu_folder, val_trials=["03_01"], test_subjects=[7]))
    assert [s.meta["trial"] for s in by_subject["test"]] == ["07_01"]
    assert [s.meta["trial"] for s in by_subject["train"]] == ["03_02", "03_03"]


def test_cmu_default_split_holds_out_one_trial_each(cmu_folder):
    splits = load_sources(_cfg(cmu_folder, include_bvh=False))
    assert [len(v) for v in (splits["train"], splits["val"], splits["test"])] == [1, 1, 1]


def test_cmu_bad_splits_and_folders(cmu_folder, tmp_path):
    with pytest.raises(ValueError, match=f"{cmu_folder}.*leaves \\['train'\\] empty"):
        load_sources(_cfg(cmu_folder, val_subjects=["03"], test_subjects=["07"]))
    with pytest.raises(ValueError, match=f"{cmu_folder}.*\\['09_01'\\], not in the folder"):
        load_sources(_cfg(cmu_folder, test_trials=["09_01"]))
    with pytest.raises(ValueError, match="quote it"):
        load_sources(_cfg(cmu_folder, test_trials=[301]))
    empty = tmp_path / "empty"
    empty.mkdir()
    with pytest.raises(ValueError, match=f"CMU folder {empty}: holds no .amc or .bvh file"):
        load_sources(_cfg(empty))
    with pytest.raises(FileNotFoundError, match="data.root"):
        load_sources(_cfg(tmp_path / "nowhere"))


def test_cmu_config_builds_windows(cmu_folder):
    conf = OmegaConf.load(CONF)
    # the default holds out a subject for test (a person never trained on) and two trials for validation
    assert conf.source == "cmu" and conf.val_trials == ["01_13", "01_14"] and conf.test_subjects == ["03"]
    assert conf.test_trials is None and conf.val_subjects is None
    assert all(isinstance(t, str) for t in [*conf.val_trials, *conf.test_subjects])
    kw = OmegaConf.to_container(conf)
    kw.pop("_target_")
    kw.update(root=str(cmu_folder), val_trials=["03_02"], test_trials=["03_03"], test_subjects=None, past_s=1.0,
              future_s=0.5, layout="UPPER8")
    dm = ForecastDataModule(**kw)
    dm.setup("fit")
    x, y = dm.dataset("train")[0][:2]
    assert tuple(x.shape) == (15, 8, 3) and tuple(y.shape) == (8, 8, 3)
    assert len(dm.dataset("val")) > 0 and len(dm.dataset("test")) > 0


# --- data=mixed: synthetic and real training windows at a ratio --------------------------------------------

def _long_amc(path: Path, repeats: int) -> None:
    """03_01's 240 trimmed frames played ``repeats`` times (renumbered): long enough for training windows."""
    lines = AMC_03_01.read_text().splitlines()
    head = [ln for ln in lines[:3] if not ln.strip().isdigit()]
    frames, block = [], []
    for ln in lines[len(head):]:
        if ln.strip().isdigit():
            if block:
                frames.append(block)
            block = []
        else:
            block.append(ln)
    frames.append(block)
    out = list(head)
    for k, block in enumerate(frames * repeats):
        out += [str(k + 1), *block]
    path.write_text("\n".join(out) + "\n")


def _mixed(cmu_folder, share):
    from hriml.data.datamodule import ForecastDataModule

    _long_amc(cmu_folder / "asfamc" / "03" / "03_01.amc", 4)  # 8 s: 76 training windows at 15 FPS

    return ForecastDataModule(source="mixed", root=str(cmu_folder), layout="UPPER8", include_bvh=False,
                              val_trials=["03_02"], test_trials=["03_03"], real_share=share, batch_size=16,
                              synthetic={"n_subjects": 3, "sequences_per_subject": 1, "duration_s": 12.0,
                                         "val_subjects": ["S02"], "test_subjects": ["S03"]})


@pytest.mark.parametrize("share", [0.0, 0.25, 0.8, 1.0])
def test_mixed_draws_the_real_share_of_training_windows_and_scores_on_real(cmu_folder, share):
    dm = _mixed(cmu_folder, share)
    dm.setup("fit")
    assert {s.meta["origin"] for s in dm.splits["val"] + dm.splits["test"]} == {"real"}
    assert {s.meta["origin"] for s in dm.splits["train"]} == {"real", "synthetic"}
    ds = dm.dataset("train")
    origin = np.array([dm.splits["train"][k].meta["origin"] == "real" for k in ds.sequence_indices()])
    drawn = np.concatenate([dm.train_dataloader().sampler.order(e).numpy() for e in range(20)])
    assert origin[drawn].mean() == pytest.approx(share, abs=0.02)
    loader = dm.train_dataloader()  # the same seed and epoch draw the same windows: resumable
    assert torch.equal(loader.sampler.order(3), dm.train_dataloader().sampler.order(3))


def test_mixed_refuses_a_share_outside_0_1(cmu_folder):
    dm = _mixed(cmu_folder, 1.5)
    dm.setup("fit")
    with pytest.raises(ValueError, match="real_share must be in \\[0, 1\\]"):
        dm.train_dataloader()


# --- experiment=real_motion: the chosen recipe trains end to end on CMU files ------------------------------

def test_the_real_motion_preset_is_the_reported_recipe_and_trains(cmu_folder, tmp_path):
    import importlib.util
    import json

    from hydra import compose, initialize_config_module

    import hriml.apps.train as train_app

    spec = importlib.util.spec_from_file_location(
        "real_motion_run", Path(__file__).resolve().parents[1] / "experiments" / "real_motion" / "run.py")
    run = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(run)
    for trial, repeats in (("01", 4), ("02", 2), ("03", 2)):  # 8 s of training, 4 s each for val and test
        _long_amc(cmu_folder / "asfamc" / "03" / f"03_{trial}.amc", repeats)
    over = ["experiment=real_motion", f"data.root={cmu_folder}", "data.include_bvh=false", "data.val_trials=[03_02]",
            "data.test_trials=[03_03]", "data.test_subjects=null", "trainer.max_steps=6",
            "trainer.val_check_interval=3", "logger=none", "evaluate.figures=false",
            "callbacks.progress_bar.refresh_rate=0", f"+run_dir={tmp_path / 'run'}"]
    with initialize_config_module("hriml.conf", version_base="1.3"):
        cfg = compose("train", overrides=over)
        recipe = run.RECIPES["poseroot_mirror_phases_b64_lr1e2"]  # its optim.lr replaces run.LR's default
        ref = compose("train", overrides=["data=cmu", "model=simlpe", "data.layout=UPPER8", *recipe])
    # the preset is the recipe that experiments/real_motion reports (its rows "simlpe poseroot_mirror_phases_b64_lr1e2")
    for key in ("data.layout", "data.batch_size", "data.train_phases", "optim.lr", "model.loss", "augment.mirror",
                "model.velocity_weight", "model.net.n_blocks"):
        assert OmegaConf.select(cfg, key) == OmegaConf.select(ref, key), key
    metrics = train_app.train(cfg)
    saved = json.loads((tmp_path / "run" / "metrics.json").read_text())
    assert saved["model"] == "simlpe" and np.isfinite(metrics["model/rel_mpjpe_mm_330"])
    assert np.isfinite(saved["zero_velocity/rel_mpjpe_mm_1000"])
