"""A pass-by replay recorded as ROS 2 messages on the seed's tracker topics, then run again from the file
(``hriml-replay scenario=passby_online record=... / from_recording=...``, issue 16): the same encounters, the
same decisions, the same table."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from hydra import compose, initialize_config_module

from hriml.apps.replay import replay
from hriml.data.passby_scene import corridor_clutter
from hriml.data.pedestrians import make_passby
from hriml.data.rosbag import detector_topics, open_bag
from hriml.perception.passby_tracking import default_tracker_config, make_detectors, simulated_encounter
from hriml.perception.people_tracker import load_tracker_config
from hriml.sim.passby_replay import run_encounter
from hriml.sim.record import PASSBY_TOPICS, passby_messages, write_mcap
from hriml.sim.recorded import read_passby_recording
from hriml.training.qtc_hmm_task import QTCSettings


class _CountScorer:
    """A stand-in for the HMMs: the log-likelihood of 'left' grows with the QTC states seen, so that every decision
    depends on the tracked chain (what the recording must reproduce)."""

    labels = ["left_early", "right_early"]

    def reset(self):
        self.states: list = []

    @property
    def n(self) -> int:
        return len(self.states)

    def push(self, states):
        self.states += [tuple(s) for s in np.asarray(states)]

    def prefix_log_likelihoods(self):
        k = sum(1 for s in self.states if s[1] < 0)  # the person's side component of QTC_C
        return np.array([0.5 * k, 0.5 * (len(self.states) - k)])


@pytest.fixture(scope="module")
def encounters():
    detectors = make_detectors(["leg_detector", "upper_body_detector"])
    rng = np.random.default_rng(4)
    return [(simulated_encounter(make_passby(side, "mid", rng, kind="robot_human"), detectors, corridor_clutter(0),
                                 seed, 10.0), r) for r, (side, seed) in enumerate([("left", 1), ("right", 2)])]


def _run(encs):
    tracker = load_tracker_config(default_tracker_config())
    scorer = _CountScorer()
    return [run_encounter(enc, scorer, scorer.labels, QTCSettings(), tracker, "max_model", 1.0, keep_tracks=True)
            for enc, _ in encs]


def test_recorded_encounters_read_back_as_they_were_and_decide_the_same(encounters, tmp_path):
    topics = detector_topics(default_tracker_config())
    first = _run(encounters)
    path = write_mcap(tmp_path / "passby.mcap",
                      passby_messages([(e, fr, r) for (e, r), (_, fr) in zip(encounters, first)], topics))
    with open_bag(path) as reader:
        have = {c.topic: c.msgcount for c in reader.connections}
    assert set(topics.values()) | set(PASSBY_TOPICS.values()) == set(have)
    assert have[PASSBY_TOPICS["meta"]] == 2 and have[PASSBY_TOPICS["robot"]] == sum(len(e.grid) for e, _ in encounters)
    back = read_passby_recording(path, topics)
    assert [r for _, r in back] == [0, 1]
    for (a, _), (b, _) in zip(back, encounters):
        np.testing.assert_allclose(a.grid, b.grid, rtol=0, atol=1e-9)
        np.testing.assert_allclose(a.pose, b.pose, rtol=0, atol=1e-12)
        assert (a.labels, a.t_closest, a.onset) == (b.labels, b.t_closest, b.onset)
        assert [m.detector for m in a.msgs] == [m.detector for m in b.msgs]
        np.testing.assert_allclose([m.t for m in a.msgs], [m.t for m in b.msgs], rtol=0, atol=1e-9)
        for ma, mb in zip(a.msgs, b.msgs):
            np.testing.assert_array_equal(ma.positions, mb.positions)
    again = _run(back)
    for (rec_a, fr_a), (rec_b, fr_b) in zip(again, first):
        assert [f["side"] for f in fr_a] == [f["side"] for f in fr_b]
        assert _same(rec_a, rec_b)


def _same(a: dict, b: dict) -> bool:
    assert a.keys() == b.keys()
    for k in a:
        if isinstance(a[k], float) and isinstance(b[k], float):
            assert a[k] == pytest.approx(b[k], abs=1e-9, nan_ok=True), k
        else:
            assert a[k] == b[k], k
    return True


@pytest.mark.slow  # two hriml-replay runs and a classifier trained (~40 s idle); the test above is the fast twin
def test_hriml_replay_records_a_passby_run_and_runs_it_again_to_the_same_table(tmp_path):
    def cfg(*extra):
        with initialize_config_module("hriml.conf", version_base="1.3"):
            return compose("replay", ["scenario=passby_online", "scenario.n_per_class=1", "mlflow=false", *extra])

    rec = tmp_path / "passby.mcap"
    first = tmp_path / "first"
    replay(cfg("scenario.train_per_class=8", f"record={rec}", f"out_dir={first}"))
    again = tmp_path / "again"
    replay(cfg(f"scenario.classifier={first / 'classifier' / 'qtc_hmm.npz'}", f"from_recording={rec}",
               f"out_dir={again}"))
    a, b = pd.read_csv(again / "records.csv"), pd.read_csv(first / "records.csv")
    assert len(a) == 6
    pd.testing.assert_frame_equal(a, b, atol=1e-9)
    pd.testing.assert_frame_equal(pd.read_csv(again / "results.csv"), pd.read_csv(first / "results.csv"), atol=1e-9)
