"""ROS 2 without ROS (issue 16 item 2): recordings read through ``hriml.data.rosbag``, the simulated loop written
as ROS 2 messages in MCAP by ``hriml.sim.record``.

Round trips from properties, never from recorded outputs: what the writer writes reads back equal (stamps to the
nanosecond, float32 joints exactly); a bag that this test writes with rosbags' own writers (ROS 2 .db3, ROS 2
MCAP, ROS 1 .bag) from a replay's sensed joints gives the same sequences and the same evaluation table as the
same samples in a CSV file; a people tracker fed the detections read back from a bag gives the tracks of the
original messages. Bad input: one clear error each, nothing written half. All data are made here.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from hydra import compose, initialize_config_module
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from rosbags.rosbag1 import Writer as Ros1Writer
from rosbags.rosbag2 import StoragePlugin
from rosbags.rosbag2 import Writer as Ros2Writer
from rosbags.typesys import Stores, get_typestore

from hriml.apps.evaluate import evaluate
from hriml.apps.replay import replay
from hriml.data.datamodule import load_sources
from hriml.data.rosbag import (
    POSE_STAMPED,
    BagError,
    detector_topics,
    open_bag,
    read_detections,
    read_motion,
    read_pose_arrays,
)
from hriml.perception.passby_tracking import default_tracker_config
from hriml.perception.people_tracker import PeopleTracker
from hriml.runtime.lineup import build_predictors
from hriml.sensing.people_detectors import LegDetector, UpperBodyDetector, detect, merge_streams
from hriml.sim.record import TOPICS, replay_messages, tracks_message, write_mcap
from hriml.sim.recorded import read_recording
from hriml.sim.scenarios import DangerZone, HandFollowing
from hriml.skeleton import get_layout
from test_predictor import tiny_checkpoint

BASELINES = ["zero_velocity", "constant_velocity"]


def _run(scn):
    preds = build_predictors([], BASELINES, scn.layout, scn.fps, 1, 3)
    return scn, scn.run(preds, repetitions=1)


@pytest.fixture(scope="module")
def hand_run():
    return _run(HandFollowing(speeds={"medium": 0.3}, duration_s=4.0, repetitions=1))


@pytest.fixture(scope="module")
def clean_run():
    """A replay whose rig misses no joint (complete windows to evaluate on)."""
    rig = {"detector": {"joint_miss_prob": 0.0}, "depth_noise": {"hole_prob": 0.0}}
    return _run(HandFollowing(speeds={"medium": 0.3}, duration_s=4.0, repetitions=1, rig=rig))


@pytest.fixture(scope="module")
def danger_run():
    return _run(DangerZone(planes=["XY"], repetitions=1))


def _ns(t_s) -> np.ndarray:
    return np.round(np.asarray(t_s) * 1e9).astype(np.int64)


# ---------------------------------------------------------------------------------------- a test's own bag writer
def _msg(ts, name: str, **fields):
    return ts.types[name](**fields)


def _header(ts, ros1: bool, t_ns: int, frame: str = "world"):
    stamp = _msg(ts, "builtin_interfaces/msg/Time", sec=int(t_ns // 10**9), nanosec=int(t_ns % 10**9))
    extra = {"seq": 0} if ros1 else {}
    return _msg(ts, "std_msgs/msg/Header", stamp=stamp, frame_id=frame, **extra)


def _pose(ts, ros1: bool, p):
    point = _msg(ts, "geometry_msgs/msg/Point", x=float(p[0]), y=float(p[1]), z=float(p[2]))
    q = _msg(ts, "geometry_msgs/msg/Quaternion", x=0.0, y=0.0, z=0.0, w=1.0)
    return _msg(ts, "geometry_msgs/msg/Pose", position=point, orientation=q)


def _message(ts, ros1: bool, msgtype: str, t_ns: int, points: np.ndarray):
    header = _header(ts, ros1, t_ns)
    if msgtype == POSE_STAMPED:
        return _msg(ts, msgtype, header=header, pose=_pose(ts, ros1, points[0]))
    return _msg(ts, msgtype, header=header, poses=[_pose(ts, ros1, p) for p in points])


def write_bag(path: Path, topics: dict, kind: str = "db3") -> Path:
    """A bag written with rosbags' writers: ``topics`` = ``{topic: (msgtype, [(stamp ns, points (K, 3)), ...])}``;
    ``kind``: ``db3`` / ``mcap`` (a rosbag2 folder) or ``ros1`` (a ``.bag`` file). Logged at the stamps."""
    ros1 = kind == "ros1"
    ts = get_typestore(Stores.ROS1_NOETIC if ros1 else Stores.LATEST)
    if ros1:
        writer = Ros1Writer(path.with_suffix(".bag"))
    else:
        plugin = StoragePlugin.MCAP if kind == "mcap" else StoragePlugin.SQLITE3
        writer = Ros2Writer(path, version=9, storage_plugin=plugin)
    with writer:
        for topic, (msgtype, msgs) in topics.items():
            conn = writer.add_connection(topic, msgtype, typestore=ts)
            for t_ns, points in msgs:
                msg = _message(ts, ros1, msgtype, int(t_ns), np.asarray(points, dtype=np.float64))
                raw = ts.serialize_ros1(msg, msgtype) if ros1 else ts.serialize_cdr(msg, msgtype)
                writer.write(conn, int(t_ns), raw)
    return path.with_suffix(".bag") if ros1 else path


def _sensed_bag(obs, path: Path, kind: str = "db3", topic: str = "/skeleton") -> Path:
    samples = list(zip(_ns(obs.capture_t), obs.joints))
    return write_bag(path, {topic: ("geometry_msgs/msg/PoseArray", samples)}, kind)


def _sensed_csv(obs, path: Path) -> Path:
    """The same samples as a CSV table of the CSV loader (timestamps: the bag's nanosecond stamps, in s)."""
    data = {"timestamp": _ns(obs.capture_t) * 1e-9}
    for k, j in enumerate(get_layout(obs.layout).joints):
        for a, axis in enumerate("xyz"):
            data[f"{j}_{axis}"] = obs.joints[:, k, a].astype(np.float64)
    pd.DataFrame(data).to_csv(path, index=False, na_rep="")
    return path


# ------------------------------------------------------------------------------------------------ the MCAP writer
def test_the_recorded_loop_reads_back_equal(hand_run, tmp_path):
    scn, records = hand_run
    path = write_mcap(tmp_path / "loop.mcap", replay_messages(records))
    obs = records[0].trace["sensed"]
    t, pos = read_pose_arrays(path, TOPICS["sensed"])
    assert np.array_equal(t, _ns(obs.capture_t))  # header stamps: the capture times
    assert np.array_equal(np.stack(pos).astype(np.float32), obs.joints, equal_nan=True)
    t_log, _ = read_pose_arrays(path, TOPICS["sensed"], stamps="log")
    assert np.array_equal(t_log, _ns(obs.arrival_t))  # logged when the robot receives the frame
    t, pos = read_pose_arrays(path, TOPICS["truth"])
    assert np.array_equal(np.stack(pos).astype(np.float32), obs.truth)
    for r in records:
        tr = r.trace
        t, pos = read_pose_arrays(path, TOPICS["ee_target"].format(p=r.predictor), types=(POSE_STAMPED,))
        assert np.array_equal(t, _ns(tr["t"])) and np.array_equal(np.concatenate(pos), tr["ee"])
        t, pos = read_pose_arrays(path, TOPICS["prediction"].format(p=r.predictor))
        ok = tr["prediction_ok"]
        assert np.array_equal(t, _ns(tr["t"][ok])) and np.array_equal(np.concatenate(pos), tr["prediction"][ok])


def test_the_record_is_a_ros2_mcap_that_foxglove_reads(hand_run, tmp_path):
    """The ros2 profile, ros2msg schemas and CDR messages, decoded by mcap-ros2-support's own decoder."""
    path = write_mcap(tmp_path / "loop.mcap", replay_messages(hand_run[1]))
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        assert reader.get_header().profile == "ros2"
        summary = reader.get_summary()
        assert {s.encoding for s in summary.schemas.values()} == {"ros2msg"}
        assert {c.message_encoding for c in summary.channels.values()} == {"cdr"}
        n = 0
        for _, channel, message, decoded in reader.iter_decoded_messages():
            n += 1
            if channel.topic == TOPICS["sensed"]:
                assert decoded.header.frame_id == "world" and len(decoded.poses) == 8
                assert message.log_time >= decoded.header.stamp.sec * 10**9 + decoded.header.stamp.nanosec
    assert n == summary.statistics.message_count > 0


def test_the_danger_zone_record_stops_the_robot_at_the_reaction(danger_run, tmp_path):
    scn, records = danger_run
    path = write_mcap(tmp_path / "dz.mcap", replay_messages(records, scn.end_effector))
    for r in records:
        with open_bag(path) as reader:
            conns = [c for c in reader.connections if c.topic == TOPICS["protective_stop"].format(p=r.predictor)]
            rows = [(t, reader.deserialize(raw, c.msgtype).data) for c, t, raw in reader.messages(conns)]
        t = np.array([x[0] for x in rows]) * 1e-9
        stopped = np.array([x[1] for x in rows])
        assert np.array_equal(stopped, t >= r.trace["t_react"] - 1e-9) and stopped.any() and not stopped.all()
        _, pos = read_pose_arrays(path, TOPICS["ee_target"].format(p=r.predictor), types=(POSE_STAMPED,))
        assert np.allclose(np.concatenate(pos), scn.end_effector)


def test_the_hook_changes_no_metric(hand_run):
    scn, records = hand_run
    untraced = scn.run(build_predictors([], BASELINES, scn.layout, scn.fps, 1, 3), repetitions=1, trace_reps=0)
    assert [r.metrics for r in untraced] == [r.metrics for r in records]
    assert all(r.trace is None for r in untraced)


def test_write_mcap_is_atomic(tmp_path, hand_run):
    target = tmp_path / "out.mcap"
    target.write_bytes(b"old")

    def failing():
        yield from replay_messages(hand_run[1])[:5]
        raise RuntimeError("simulation failed")

    with pytest.raises(RuntimeError):
        write_mcap(target, failing())
    assert target.read_bytes() == b"old" and sorted(p.name for p in tmp_path.iterdir()) == ["out.mcap"]
    with pytest.raises(ValueError, match="ending in .mcap"):
        write_mcap(tmp_path / "out.bag", [])
    assert not (tmp_path / "out.bag").exists()


# -------------------------------------------------------------------------------------------------- the reader
@pytest.mark.parametrize("kind", ["db3", "mcap", "ros1"])
def test_a_bag_of_sensed_joints_loads_as_the_same_csv(hand_run, tmp_path, kind):
    obs = hand_run[1][0].trace["sensed"]
    bag = _sensed_bag(obs, tmp_path / "rec", kind)
    csv = _sensed_csv(obs, tmp_path / "rec.csv")
    common = {"fps": 15.0, "layout": "UPPER8"}
    from_bag = load_sources({"source": "rosbag", "path": str(bag), "topics": {"poses": "/skeleton"},
                             "bag_layout": "UPPER8", **common})["test"]
    from_csv = load_sources({"source": "csv", "paths": [str(csv)], **common})["test"]
    assert len(from_bag) == len(from_csv) == 1
    assert np.array_equal(from_bag[0].poses, from_csv[0].poses, equal_nan=True)
    assert np.array_equal(from_bag[0].confidence, from_csv[0].confidence) and from_bag[0].fps == 15.0


def test_a_joint_order_maps_poses_by_name_and_gaps_split(tmp_path):
    lay = get_layout("UPPER8")
    order = list(reversed(lay.joints))[:6]  # a skeleton that publishes six joints, reversed
    base = np.linspace([0, 0, 1.0], [0.3, 0.0, 1.6], 8)  # eight joints ~0.08 m apart
    frames = [(k * 50_000_000 + (2 * 10**9 if k >= 30 else 0), base[[lay.index(j) for j in order]] + 0.01 * k)
              for k in range(60)]  # 20 Hz, a 2 s gap after frame 29
    bag = write_bag(tmp_path / "b", {"/body": ("geometry_msgs/msg/PoseArray", frames)})
    seqs = read_motion(bag, "/body", "UPPER8", joint_order=order, max_gap_s=1.0)
    assert [len(s) for s in seqs] == [30, 30] and seqs[1].meta["t0"] == pytest.approx(3.5)
    missing = [lay.index(j) for j in lay.joints if j not in order]
    assert np.isnan(seqs[0].poses[:, missing]).all() and (seqs[0].confidence[:, missing] == 0).all()
    assert np.allclose(seqs[0].poses[3, lay.index(order[0])], base[lay.index(order[0])] + 0.03)


def _detections(seed: int = 0) -> list:
    """Two people walking past a static robot, seen by the leg and the upper-body detector."""
    t = np.arange(0, 8, 0.05)
    people = np.stack([np.column_stack([1 + 0.6 * t, np.full_like(t, 2.0)]),
                       np.column_stack([6 - 0.5 * t, np.full_like(t, -1.0)])])
    robot = np.zeros((len(t), 3))
    rng = np.random.default_rng(seed)
    return merge_streams(*(detect(spec, t, people, robot, seed=rng) for spec in (LegDetector(), UpperBodyDetector())))


def test_detections_read_back_and_track_as_the_originals(tmp_path):
    msgs = _detections()
    topics = detector_topics(default_tracker_config())
    assert topics == {"upper_body_detector": "/upper_body_detector/bounding_box_centres",
                      "leg_detector": "/to_pose_array/leg_detector"}
    per_topic = {topics[name]: ("geometry_msgs/msg/PoseArray",
                                [(_ns(m.t), np.column_stack([m.positions, np.zeros(len(m.positions))]))
                                 for m in msgs if m.detector == name]) for name in topics}
    back = read_detections(write_bag(tmp_path / "people", per_topic, "mcap"), topics)
    assert [(m.detector, len(m.positions)) for m in back] == [(m.detector, len(m.positions)) for m in msgs]
    assert all(np.array_equal(a.positions, b.positions) and abs(a.t - b.t) < 1e-9 for a, b in zip(back, msgs))
    tracks = []
    for stream in (msgs, back):
        tracker = PeopleTracker(default_tracker_config())
        for m in stream:
            tracker.add_detections(m.detector, m.t, m.positions)
        tracks.append(tracker.arrays())
    assert np.array_equal(tracks[0][0], tracks[1][0]) and len(tracks[0][0]) >= 1
    assert np.allclose(tracks[0][1], tracks[1][1], atol=1e-6)
    # the tracks as a PoseArray read back with their positions
    ids, xy, vxy = tracks[1]
    path = write_mcap(tmp_path / "tracks.mcap", [tracks_message("/people_tracker/pose_array", 8.0, xy, vxy)])
    _, pos = read_pose_arrays(path, "/people_tracker/pose_array")
    assert np.array_equal(pos[0][:, :2], xy)


def test_a_pose_stamped_detector_gives_one_detection_per_message(tmp_path):
    frames = [(k * 10**8, [[1.0 + k, 2.0, 0.0]]) for k in range(3)]
    bag = write_bag(tmp_path / "ps", {"/person": (POSE_STAMPED, frames)})
    got = read_detections(bag, {"leg_detector": "/person"})
    assert [m.positions.tolist() for m in got] == [[[1.0, 2.0]], [[2.0, 2.0]], [[3.0, 2.0]]]
    assert [m.t for m in got] == pytest.approx([0.0, 0.1, 0.2]) and all((m.source == -1).all() for m in got)


# --------------------------------------------------------------------------------------------- the commands
def _compose(config: str, overrides: list[str]):
    with initialize_config_module(config_module="hriml.conf", version_base="1.3"):
        return compose(config, overrides=overrides)


@pytest.fixture(scope="module")
def upper8_ckpt(tmp_path_factory) -> Path:
    return tiny_checkpoint(tmp_path_factory.mktemp("rosbag_models") / "upper8", "seq2seq_t2v64", layout="UPPER8",
                           t_out=15)


def test_hriml_evaluate_on_a_bag_gives_the_table_of_the_same_csv(clean_run, upper8_ckpt, tmp_path):
    obs = clean_run[1][0].trace["sensed"]
    bag, csv = _sensed_bag(obs, tmp_path / "rec"), _sensed_csv(obs, tmp_path / "rec.csv")
    base = [f"ckpt={upper8_ckpt}", "figures=false", "threads=1"]
    m_bag = evaluate(_compose("evaluate", base + ["data=rosbag", f"data.path={bag}", "data.topics.poses=/skeleton",
                                                  f"out_dir={tmp_path / 'bag'}"]))
    m_csv = evaluate(_compose("evaluate", base + ["data=csv", f"data.paths=[{csv}]", f"out_dir={tmp_path / 'csv'}"]))
    assert m_bag["n_windows"] == m_csv["n_windows"] > 0 and m_bag["files"] == [str(bag)]
    for table in ("summary.csv", "metrics.csv"):
        pd.testing.assert_frame_equal(pd.read_csv(tmp_path / "bag" / table), pd.read_csv(tmp_path / "csv" / table))


def test_hriml_evaluate_names_the_topics_a_bag_has(hand_run, upper8_ckpt, tmp_path):
    bag = _sensed_bag(hand_run[1][0].trace["sensed"], tmp_path / "rec")
    out = tmp_path / "out"
    cfg = _compose("evaluate", [f"ckpt={upper8_ckpt}", "data=rosbag", f"data.path={bag}", "data.topics.poses=/body",
                                f"out_dir={out}"])
    with pytest.raises(BagError, match=r"no topic '/body' \(topics.poses\); its topics: /skeleton "
                                       r"\(geometry_msgs/msg/PoseArray\)"):
        evaluate(cfg)  # a ValueError: hriml-evaluate prints it as one line and exits with 2
    assert not out.exists()


def test_hriml_replay_records_the_loop_it_ran(tmp_path):
    env = dict(os.environ, HYDRA_FULL_ERROR="0")
    env.pop("HRIML_DEBUG", None)
    run, rec = tmp_path / "run", tmp_path / "rec" / "loop.mcap"
    r = subprocess.run([sys.executable, "-m", "hriml.apps.replay", "scenario.repetitions=1", "scenario.duration_s=4",
                        "variants=[medium]", "mlflow=false", "figures=false", f"record={rec}",
                        f"hydra.run.dir={run}"], capture_output=True, text=True, timeout=300, env=env, cwd=tmp_path)
    assert r.returncode == 0, r.stderr[-3000:]
    rows = pd.read_csv(run / "records.csv")
    with open_bag(rec) as reader:
        counts = {c.topic: c.msgcount for c in reader.connections}
    assert counts[TOPICS["sensed"]] == rows["n_frames"].iloc[0]
    for name in BASELINES:
        assert counts[TOPICS["ee_target"].format(p=name)] == rows.set_index("predictor").loc[name, "n_ticks"]
    again = tmp_path / "again"  # the recording, run again by the app: the same table
    replay(_compose("replay", ["scenario.duration_s=4", "mlflow=false", "figures=false", f"from_recording={rec}",
                               f"out_dir={again}"]))
    pd.testing.assert_frame_equal(pd.read_csv(again / "results.csv"), pd.read_csv(run / "results.csv"))
    assert (again / "results.md").read_text().split("\n#")[0] == (run / "results.md").read_text().split("\n#")[0]


@pytest.mark.parametrize("which", ["hand_run", "danger_run"])
def test_a_recorded_repetition_runs_again_to_the_same_metrics(which, request, tmp_path):
    scn, records = request.getfixturevalue(which)
    path = write_mcap(tmp_path / "loop.mcap", replay_messages(records, getattr(scn, "end_effector", None)))
    truth, obs = read_recording(path, scn.name)
    original = records[0].trace
    assert (truth.variant, truth.rep) == (records[0].variant, 0) and truth.info == original["truth"].info
    np.testing.assert_array_equal(obs.joints, original["sensed"].joints)  # NaN where the rig missed, else exact
    np.testing.assert_array_equal(obs.confidence, original["sensed"].confidence)
    np.testing.assert_allclose(obs.arrival_t, original["sensed"].arrival_t, rtol=0, atol=1e-9)
    np.testing.assert_array_equal(truth.poses, original["truth"].poses)
    again = scn.run_recorded(build_predictors([], BASELINES, scn.layout, scn.fps, 1, 3), truth, obs)
    first = [r for r in records if (r.variant, r.rep) == (truth.variant, 0)]
    assert [r.predictor for r in again] == [r.predictor for r in first] == BASELINES
    for a, b in zip(again, first):
        numeric = {k: v for k, v in b.metrics.items() if isinstance(v, float)}
        assert {k: a.metrics[k] for k in numeric} == pytest.approx(numeric, rel=1e-9, abs=1e-9, nan_ok=True)
        assert a.times.n_ticks == b.times.n_ticks and a.times.n_frames == b.times.n_frames


def test_a_recording_of_another_scenario_or_without_its_truth_is_one_error(hand_run, danger_run, tmp_path):
    path = write_mcap(tmp_path / "loop.mcap", replay_messages(hand_run[1]))
    with pytest.raises(ValueError, match="recording of scenario 'hand_following', but the configured scenario is "
                                         "'danger_zone_enter'"):
        read_recording(path, "danger_zone_enter")
    bare = write_mcap(tmp_path / "bare.mcap", [m for m in replay_messages(hand_run[1]) if m.topic != TOPICS["motion"]])
    with pytest.raises(BagError, match="no topic '/hriml/truth/motion'"):
        read_recording(bare, "hand_following")
    with pytest.raises(ValueError, match="is not one of this scenario's"):
        scn = HandFollowing(speeds={"slow": 0.1}, duration_s=4.0, repetitions=1)
        scn.run_recorded({}, *read_recording(path, "hand_following"))
    with pytest.raises(FileNotFoundError, match="from_recording=.*no such file"):
        replay(_compose("replay", [f"from_recording={tmp_path / 'none.mcap'}", f"out_dir={tmp_path / 'o'}"]))


# ------------------------------------------------------------------------------------------------- bad input
@pytest.fixture()
def skeleton_bag(tmp_path) -> Path:
    frames = [(k * 66_000_000, np.zeros((8, 3))) for k in range(3)]
    return write_bag(tmp_path / "b", {"/skeleton": ("geometry_msgs/msg/PoseArray", frames),
                                      "/goal": (POSE_STAMPED, frames[:1])})


def test_a_bag_without_the_mapped_topic_lists_its_topics(skeleton_bag):
    with pytest.raises(BagError, match="no topic '/body' .*its topics: /goal .*PoseStamped.*, /skeleton"):
        read_motion(skeleton_bag, "/body")


def test_a_topic_of_another_type_names_both(skeleton_bag):
    with pytest.raises(BagError, match="topic /goal holds geometry_msgs/msg/PoseStamped .*expects "
                                       "geometry_msgs/msg/PoseArray"):
        read_motion(skeleton_bag, "/goal")
    with pytest.raises(BagError, match="has 8 poses, the joint order .* has 17"):
        read_motion(skeleton_bag, "/skeleton", "INHARD17")


def test_a_truncated_mcap_names_the_file(hand_run, tmp_path):
    path = write_mcap(tmp_path / "loop.mcap", replay_messages(hand_run[1]))
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(path.read_bytes()[: path.stat().st_size // 2])
    with pytest.raises(BagError, match=f"{cut} is not a readable bag .*truncated"):
        read_motion(cut, TOPICS["sensed"])


def test_paths_that_are_no_bag(tmp_path):
    with pytest.raises(FileNotFoundError, match="missing.mcap does not exist"):
        read_motion(tmp_path / "missing.mcap", "/skeleton")
    with pytest.raises(BagError, match="no metadata.yaml"):
        read_motion(tmp_path, "/skeleton")
    (tmp_path / "poses.csv").write_text("t\n")
    with pytest.raises(BagError, match="expected a rosbag2 folder or a file ending in"):
        read_motion(tmp_path / "poses.csv", "/skeleton")


def test_replay_refuses_a_record_that_is_not_mcap_before_running(tmp_path):
    out = tmp_path / "run"
    cfg = _compose("replay", [f"record={tmp_path / 'loop.bag'}", f"out_dir={out}"])
    with pytest.raises(ValueError, match="ending in .mcap"):
        replay(cfg)
    cfg = _compose("replay", ["scenario=multihuman_perception", f"record={tmp_path / 'x.mcap'}", f"out_dir={out}"])
    with pytest.raises(ValueError, match=r"only \[.*'passby_online'.*\] are recorded, not scenario kind "
                                         "'multihuman_perception'"):
        replay(cfg)
    assert not out.exists()
