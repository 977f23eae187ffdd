"""hriml-bench passby-real (issue 18 item 4): the leave-one-scene-out splitter, the baselines, the rows of the table,
a constructed case whose answer is known, and one end-to-end run on the trimmed real files."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from hriml.bench.passby_real import (
    RULES,
    Fold,
    Sample,
    fold_rows,
    generator_encounters,
    loso_splits,
    main,
    majority,
    results_table,
    run_loso,
    whole_approach_chain,
)
from hriml.data.encounters import extract_encounters, side_vote
from hriml.data.eth_ucy import Trajectory
from hriml.qsr.states import state_index

DATA = Path(__file__).parent / "data" / "pedestrians"
SCENES = ("a", "b", "c", "d")


def _states(rows) -> np.ndarray:
    return state_index(np.array(rows, dtype=np.int8))


def _chain(side: str, timing: str) -> np.ndarray:
    """Legal QTC_C chains, one per class, told apart by their side symbols and their first state."""
    s = -1 if side == "left" else 1
    approach = [[-1, -1, s, s]] if timing == "none" else [[-1, -1, 0, 0], [-1, -1, s, s]]
    return _states(approach + [[0, 0, s, s], [1, 1, s, s]])


def _sample(scene: str, side: str, timing: str, direction: str = "opposite") -> Sample:
    chain = _chain(side, timing)
    return Sample(scene, direction, side, timing, chain, len(chain) - 2, {r: side for r in RULES})


def test_leave_one_scene_out_never_trains_on_the_test_scene():
    samples = [_sample(sc, side, "mid") for sc in SCENES for side in ("left", "right", "right")]
    splits = loso_splits(samples)
    assert [t for t, _, _ in splits] == list(SCENES)  # every scene tested once
    for test_scene, train, test in splits:
        assert all(s.scene != test_scene for s in train)
        assert all(s.scene == test_scene for s in test)
        assert len(train) + len(test) == len(samples)


def test_majority_is_the_training_labels_majority():
    assert majority(["left", "right", "right"]) == "right"
    assert majority(["right", "left"]) == "left"  # a tie: the first in sorted order
    assert majority([]) == "none"
    # training: mostly right; the test scene: only left -> the majority row scores 0 %, not the test's own 100 %
    train = [_sample("a", "right", "none")] * 3 + [_sample("a", "left", "mid")]
    test = [_sample("b", "left", "mid")] * 4
    rows = pd.DataFrame(fold_rows(Fold("loso", "a", "b", None, train, test), ["opposite"]))
    side = rows[(rows["task"] == "side")].set_index("method")
    assert side.loc["majority", "correct"] == 0 and side.loc["majority", "n"] == 4
    assert side.loc["chance", "correct"] == pytest.approx(4 / 2)
    timing = rows[(rows["task"] == "side_timing")].set_index("method")
    assert timing.loc["majority", "correct"] == 0
    assert timing.loc["chance", "correct"] == pytest.approx(4 / 2)  # two classes in training


def test_separable_chains_are_classified_perfectly_on_every_held_out_scene():
    classes = [("left", "mid"), ("left", "none"), ("right", "mid"), ("right", "none")]
    samples = [_sample(sc, side, timing) for sc in SCENES for side, timing in classes for _ in range(2)]
    samples += [_sample(sc, "left", "mid", "crossing") for sc in SCENES]
    df = results_table(run_loso(samples, ["seed"]))
    main_rows = df[(df["experiment"] == "loso") & (df["population"] == "opposite")]
    for task, chance in (("side", 50.0), ("side_timing", 25.0)):
        d = main_rows[main_rows["task"] == task].set_index(["method", "test_scene"])
        assert set(d.index.get_level_values("test_scene")) == {*SCENES, "pooled"}
        assert d.loc[("hmm_seed", "pooled"), "accuracy"] == 100.0
        assert d.loc[("hmm_seed", "pooled"), "n"] == len(SCENES) * 8
        assert d.loc[("chance", "pooled"), "accuracy"] == pytest.approx(chance)
        assert np.isnan(d.loc[("chance", "pooled"), "ci_low"])
        assert d.loc[("hmm_seed", "pooled"), "ci_low"] < 100.0 <= d.loc[("hmm_seed", "pooled"), "ci_high"]
    # the side from the states up to the closest point: the side symbols are there already
    side = main_rows[(main_rows["task"] == "side") & (main_rows["test_scene"] == "pooled")].set_index("method")
    assert side.loc["hmm_seed_approach", "accuracy"] == 100.0
    assert set(RULES) <= set(side.index)
    crossing = df[(df["population"] == "crossing") & (df["method"] == "hmm_seed") & (df["test_scene"] == "pooled")]
    assert crossing["n"].tolist() == [len(SCENES)] and crossing["accuracy"].tolist() == [100.0]


def _walk(person: int, t: np.ndarray, start, velocity) -> Trajectory:
    v = np.broadcast_to(np.asarray(velocity, float), (t.size, 2)).copy()
    return Trajectory(person, t, np.asarray(start, float) + t[:, None] * v, v)


def test_whole_approach_chain_runs_from_the_first_common_time_to_the_closest_point():
    t = np.arange(0, 141) / 10.0  # 14 s; l appears at 0.5 s
    k = _walk(1, t, (-7.5, 0.0), (1.25, 0.0))
    l = _walk(2, t[5:], (10.0, 0.5), (-1.25, 0.0))  # noqa: E741 -- level at 7 s, 0.5 m apart
    (enc,) = extract_encounters({1: k, 2: l}, 10.0)
    assert enc.t_closest == pytest.approx(7.0) and enc.side == "right" and enc.t[0] == pytest.approx(2.0)
    chain = whole_approach_chain(enc, {1: k, 2: l})  # longer than the encounter's 5 s window
    assert chain.timestamps[0] == pytest.approx(0.6) and chain.timestamps[-1] <= 7.0 + 1e-9
    assert side_vote(chain, enc.t_closest) == "right"


def test_generator_encounters_are_measured_like_the_real_ones():
    # the generator's pass-bys sampled at 2.5 Hz and extracted by the real scenes' rule: one head-on encounter each,
    # with the generator's own side and timing (hriml.data.encounters' check on 180 trials)
    encs = generator_encounters(seed=3, n_per_class=1)
    assert [e.direction for e in encs] == ["opposite"] * 6
    assert [e.labels["class"] for e in encs] == ["left_early", "left_mid", "left_late", "right_early", "right_mid",
                                                 "right_late"]


def test_one_run_on_the_trimmed_real_files_writes_every_table(tmp_path):
    out = tmp_path / "passby_real"
    assert main(["--data", str(DATA), "--out", str(out), "--seeds", "0", "--n-sim-train", "2", "--n-sim-test", "1",
                 "--n-stats", "1"]) == 0
    df = pd.read_csv(out / "results.csv")
    assert {"experiment", "train", "test_scene", "population", "task", "method", "preset", "seed", "n", "correct",
            "ties", "accuracy", "ci_low", "ci_high"} <= set(df.columns)
    assert set(df["experiment"]) == {"loso", "sim_to_real", "sim_to_sim", "real_to_sim"}
    loso = df[(df["experiment"] == "loso") & (df["population"] == "opposite") & (df["test_scene"] == "pooled")]
    hmms = {f"hmm_{p}{a}" for p in ("seed", "strands") for a in ("", "_approach")}
    assert set(loso[loso["task"] == "side"]["method"]) == {"chance", "majority", *RULES, *hmms}
    assert set(loso[loso["task"] == "side_timing"]["method"]) == {"chance", "majority", *hmms}
    scenes = {p.stem for p in DATA.glob("*.txt")}
    assert set(df[df["experiment"] == "loso"]["test_scene"]) == scenes | {"pooled"}
    assert set(df[df["experiment"] == "sim_to_real"]["test_scene"]) == scenes | {"pooled"}
    assert set(df[df["experiment"] == "real_to_sim"]["test_scene"]) == {"synthetic"}
    majority_side = df[(df["experiment"] == "loso") & (df["population"] == "opposite") & (df["task"] == "side")
                       & (df["method"] == "majority")]
    n_opposite = majority_side[majority_side["test_scene"] == "pooled"]["n"].item()
    assert n_opposite == majority_side[majority_side["test_scene"] != "pooled"]["n"].sum() > 0
    for name in ("README.md", "loso_opposite_side.md", "loso_opposite_side_timing.csv", "real_vs_generator.md",
                 "confusion_loso_hmm_seed_side_timing.csv", "figures/accuracy.png", "figures/confusion_loso.png",
                 "figures/real_vs_generator.png"):
        assert (out / name).is_file(), name
    C = pd.read_csv(out / "confusion_loso_hmm_seed_side.csv", index_col=0)
    assert C.to_numpy().sum() == n_opposite
