"""``hriml-replay``: exported forecasters judged by what they do for a robot, in the seed's robot tests.

Examples::

    hriml-replay 'models=[outputs/train/<run>/export/seq2seq_t2v64.onnx]'        # Table 2 + Fig. 5
    hriml-replay scenario=danger_enter 'models=[...]'                           # Table 3
    hriml-replay scenario=danger_exit 'models=[...]'                            # Table 4
    hriml-replay scenario=danger_enter_iso 'models=[...]'                       # ISO/TS 15066 zone rule
    hriml-replay scenario.repetitions=2 'scenario.speeds={medium: 0.3}'         # a quick look, baselines only
    hriml-replay scenario=multihuman_perception scenario.pose3d_model=<pose3d.onnx>  # perception chain latency
    hriml-replay scenario=passby_online scenario.classifier=<qtc_hmm.npz or .onnx>   # pass-by side, online
    hriml-replay 'models=[...]' record=run.mcap                                  # + the loop as ROS 2 messages
    hriml-replay 'models=[other.onnx]' from_recording=run.mcap                   # that repetition, other models

``scenario=multihuman_perception`` (kind ``multihuman_perception``) is handled by
:func:`hriml.sim.perception_replay.perception_replay`; it ignores ``models``, ``baselines``, ``reference``,
``repetitions`` and ``variants``.

Every model (``.onnx`` from ``hriml-export`` on ONNX Runtime, or a ``.ckpt`` on PyTorch) and every baseline
in ``baselines`` runs through the same sensing frames of each repetition (:mod:`hriml.sim.scenarios`). The
run folder gets ``records.csv`` (one row per variant x predictor x repetition), ``results.{csv,md}`` in the
layout of the seed's table (the markdown ends with the timing table), ``timing.{csv,md}`` (per-step time of
sensing, prediction and control, and the real-time factor), ``calibration.{csv,md}`` (the rig's
thermal-to-depth mapping, pseudo-inverse vs DLT), ``figures/`` and ``config.yaml``; with ``mlflow=true``
also a run of the MLflow experiment ``hriml-replay``. ``record=<file>.mcap`` (hand following and the danger
zone) also writes the first repetition's sensed joints, forecasts and robot commands of every predictor as ROS 2
messages in an MCAP file that Foxglove opens (:mod:`hriml.sim.record`); ``from_recording=<that file>`` runs
the configured predictors over the recorded repetition's frames instead of the simulated rig's, scored against
its recorded truth (:mod:`hriml.sim.recorded`; the same scenario config, one repetition).
``animate=true`` (the same two) writes ``animations/<scenario>_<variant>.gif``: the first repetition moving, from
above and from the front (:mod:`hriml.sim.replay_animation`).
"""

from __future__ import annotations

import json
import logging
import time
from pathlib import Path

import hydra
from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig, OmegaConf

from hriml.apps._cli import fast_help, user_errors
from hriml.files import atomic_write_text
from hriml.runtime.lineup import build_predictors
from hriml.sim import report
from hriml.sim.passby_replay import passby_replay
from hriml.sim.perception_replay import perception_replay
from hriml.sim.record import replay_messages, write_mcap
from hriml.sim.recorded import read_recording
from hriml.sim.replay_animation import write_repetition_gifs
from hriml.sim.scenarios import SCENARIOS
from hriml.tables import write_table
from hriml.training.tracking import log_replay_run

log = logging.getLogger("hriml.replay")

RECORDED = {*SCENARIOS, "passby_online"}  # the scenario kinds that record= writes and from_recording= reads

TITLES = {
    "hand_following": "Hand following (seed Table 2): RMSE of the end effector against the hand",
    "danger_zone_enter": "Danger zone, hand moving toward the robot (seed Table 3): reaction times",
    "danger_zone_exit": "Danger zone, hand moving away from the robot (seed Table 4): reaction times",
}


def build_scenario(cfg: dict):
    """A scenario object from its config (the ``scenario/`` group); unknown keys are an error."""
    cfg = dict(cfg)
    kind = cfg.pop("kind", None)
    cfg.pop("name", None)
    if kind not in SCENARIOS:
        raise ValueError(f"scenario.kind: expected one of {sorted(SCENARIOS)}, got {kind!r}")
    try:
        return SCENARIOS[kind](**cfg)
    except TypeError as e:
        raise ValueError(f"scenario ({kind}): {e}") from None


def _notes(scn, cfg, df) -> list[str]:
    notes = [
        f"{df['rep'].nunique()} repetitions per row (seed {scn.seed}); every predictor sees the same sensor "
        "frames in a repetition",
        f"reference row ('pose prediction: no'): {cfg.reference}; improvement = 100 (reference - value) / reference",
        f"lead {scn.lead_s:g} s (models and constant velocity), control at {scn.control_hz:g} Hz, rig "
        f"{scn.layout} at {scn.fps:g} FPS model rate",
    ]
    if scn.name == "hand_following":
        notes.append("RMSE over the moving part of each repetition; Overall = Eq. 12 (all three axes)")
    else:
        notes.append("reaction time = robot's zone event - start of the hand's motion; true_time = the true "
                     "hand meeting the same rule; delay = reaction - true (negative: before the true crossing); "
                     "abs_delay_s = mean |delay|; early_events = zone events before the hand moved (false alarms)")
        notes.append(f"zone rule: {scn.zone_cfg}")
    return notes


def _record_path(cfg: DictConfig) -> Path | None:
    """``record``: the MCAP file to write (checked before anything runs), or ``None``."""
    record = cfg.get("record")
    if not record:
        return None
    if cfg.scenario.get("kind") not in RECORDED:
        raise ValueError(f"record={record}: only {sorted(RECORDED)} are recorded, not scenario kind "
                         f"{cfg.scenario.get('kind')!r}")
    if Path(str(record)).suffix.lower() != ".mcap":
        raise ValueError(f"record={record}: expected a file name ending in .mcap")
    return Path(str(record)).expanduser()


def _recording_path(cfg: DictConfig) -> Path | None:
    """``from_recording``: the recorded repetition to run again (checked before anything runs), or ``None``."""
    recording = cfg.get("from_recording")
    if not recording:
        return None
    if cfg.scenario.get("kind") not in RECORDED:
        raise ValueError(f"from_recording={recording}: only {sorted(RECORDED)} run from a recording, not scenario "
                         f"kind {cfg.scenario.get('kind')!r}")
    path = Path(str(recording)).expanduser()
    if not path.exists():
        raise FileNotFoundError(f"from_recording={recording}: no such file or folder (a recording of "
                                "hriml-replay ... record=<file>.mcap)")
    return path


def replay(cfg: DictConfig) -> dict:
    record = _record_path(cfg)
    recording = _recording_path(cfg)
    if cfg.get("animate") and cfg.scenario.get("kind") not in SCENARIOS:
        raise ValueError(f"animate=true: only the robot tests {sorted(SCENARIOS)} are animated, not scenario kind "
                         f"{cfg.scenario.get('kind')!r}")
    if cfg.scenario.get("kind") == "multihuman_perception":  # the perception chain in a multi-human task
        return perception_replay(cfg)
    if cfg.scenario.get("kind") == "passby_online":  # the pass-by HMMs online on the people tracker's output
        return passby_replay(cfg, record, recording)
    threads = int(cfg.threads) if cfg.get("threads") else None
    if threads:
        import torch  # heavy: only to limit a model's threads

        torch.set_num_threads(threads)
    scn_cfg = OmegaConf.to_container(cfg.scenario, resolve=True)
    out = Path(cfg.out_dir) if cfg.out_dir else Path(HydraConfig.get().runtime.output_dir)
    t0 = time.perf_counter()
    scn = build_scenario(scn_cfg)
    predictors = build_predictors(list(cfg.models), list(cfg.baselines), scn.layout, scn.fps, threads,
                                  cfg.constant_velocity_frames)
    if cfg.reference not in predictors:
        raise ValueError(f"reference {cfg.reference!r} is not among the predictors {list(predictors)}")
    scn.check(predictors)
    out.mkdir(parents=True, exist_ok=True)
    atomic_write_text(out / "config.yaml", OmegaConf.to_yaml(cfg, resolve=True))
    if recording:  # a recorded repetition's frames, with these predictors (hriml.sim.recorded)
        truth, obs = read_recording(recording, scn.name)
        reps = 1
        log.info("%s: the recorded %s repetition %d of %s x predictors %s", scn.name, truth.variant, truth.rep,
                 recording, list(predictors))
        records = scn.run_recorded(predictors, truth, obs)
    else:
        reps = cfg.repetitions if cfg.repetitions is not None else scn.repetitions
        variants = list(cfg.variants) if cfg.variants is not None else None
        log.info("%s: %s x %d repetitions x predictors %s", scn.name, variants or scn.variants, reps,
                 list(predictors))
        records = scn.run(predictors, variants=variants, repetitions=reps, trace_reps=reps,
                          progress=lambda s: log.info(s))
    if record:  # the first repetition's loop as ROS 2 messages (Foxglove)
        write_mcap(record, replay_messages(records, getattr(scn, "end_effector", None)))
        log.info("recorded the loop of %s repetition 0 in %s", records[0].variant, record)
    df = report.records_frame(records)
    atomic_write_text(out / "records.csv", df.to_csv(index=False))
    title = TITLES.get(scn.name, scn.name)
    if scn.name == "hand_following":
        table = report.rmse_table(df, cfg.reference)
    else:
        table = report.reaction_table(df, cfg.reference)
    write_table(table, out, "results", title, _notes(scn, cfg, df))
    timing = report.timing_table(df)
    write_table(timing, out, "timing", f"Per-step time of each stage: {scn.name}",
                       ["truth = generating the true motion; sensing per delivered frame; prediction and control "
                        "per control tick; real_time_factor = simulated s / wall s of all four stages",
                        "fallback_tick_pct: ticks on which the model's stream refused (a gap or a joint missing "
                        "too long in its window) and the newest wrist measurement was used; held_tick_pct: no "
                        "fresh measurement either, the last reference held",
                        f"threads = {threads}; rig calibration (once per scenario) {scn.calibration_s:.2f} s"])
    # one comparison document: the behaviour table, then each predictor's per-step times
    atomic_write_text(out / "results.md", (out / "results.md").read_text() + "\n#" + (out / "timing.md").read_text())
    write_table(scn.calibration.table.reset_index(), out, "calibration",
                       "Thermal -> depth pixel mapping fitted on the simulated calibration recording",
                       [f"the scenario uses: {scn.rig.mapping}"])
    figures = []
    if cfg.figures:
        if scn.name == "hand_following":
            for v in dict.fromkeys(df["variant"]):
                figures.append(report.plot_hand_following(records, out / "figures" / f"fig5_{v}.png", v,
                                                          cfg.reference))
        else:
            figures.append(report.plot_reactions(table, out / "figures" / "reaction_times.png", title))
    if cfg.get("animate"):  # the first repetition of each variant, every predictor (hriml.sim.replay_animation)
        log.info("animations: %s", ", ".join(map(str, write_repetition_gifs(records, scn, out / "animations",
                                                                            cfg.reference))))
    seconds = time.perf_counter() - t0
    summary = {"scenario": scn.name, "predictors": list(predictors), "repetitions": int(reps),
               "seconds": seconds, "out": str(out)}
    atomic_write_text(out / "summary.json", json.dumps(summary, indent=2))
    if cfg.mlflow:
        summary["mlflow_run_id"] = _log_mlflow(cfg, scn, table, timing, out)
        atomic_write_text(out / "summary.json", json.dumps(summary, indent=2))
    log.info("%s\n\n%s", title, (out / "results.md").read_text())
    log.info("results in %s (%.1f s)", out, seconds)
    return summary


def _log_mlflow(cfg, scn, table, timing, out: Path) -> str | None:
    """One run of experiment ``hriml-replay``: parameters, headline metrics, the run folder's files."""
    params = {"scenario": scn.name, "models": ",".join(str(m) for m in cfg.models) or "-",
              "baselines": ",".join(cfg.baselines) or "-", "seed": scn.seed, "lead_s": scn.lead_s}
    metrics = {}
    for r in table.itertuples(index=False):
        d = r._asdict()
        if "rmse_m" in d:
            metrics[f"{d['predictor']}/rmse_{d['direction'].lower()}_{d['speed']}"] = d["rmse_m"]
        else:
            metrics[f"{d['predictor']}/reaction_s_{d['space']}"] = d["reaction_time_s"]
    for r in timing.itertuples(index=False):
        metrics[f"{r.predictor}/real_time_factor"] = r.real_time_factor
    return log_replay_run(f"{scn.name}_{out.name}", params, metrics, out)


@fast_help("hriml-replay", "replay", "the seed's robot tests in simulation (scenario=...): models and baselines "
           "through a simulated sensor rig and the robot loop")
@hydra.main(config_path="../conf", config_name="replay", version_base="1.3")
@user_errors("hriml-replay")
def main(cfg: DictConfig) -> None:
    replay(cfg)


if __name__ == "__main__":
    main()
