# @package _global_
# hriml-train task=qtc_hmm: the pass-by experiment of seed 003 §III. Six QTC_C HMMs (left / right x early / mid /
# late circumvention, 500 ms apart) are trained by Baum-Welch on clean human-human pass-bys (motion-capture-like),
# then classify QTC chains made from the people tracker's output on simulated robot sensors (a robot driving
# straight down a corridor, a person circumventing it).
#   hriml-train task=qtc_hmm                              # the default experiment (about 1 min on 2 CPU cores)
#   hriml-train task=qtc_hmm qtc_hmm.preset=strands       # the STRANDS library's HMM values instead of the seed's
#   hriml-train task=qtc_hmm qtc_hmm.tracker.detectors.leg_detector.matching_algorithm=NN
# The run folder gets qtc_hmm.npz (the classifier), metrics.json, results.{csv,md}, confusion.{csv,md},
# figures/hmm_<label>.png (Fig. 8) and config.yaml (and an MLflow run in experiment hriml-qtc-hmm).
defaults:
  - /people_tracker@qtc_hmm.tracker: default
  - _self_

task:
  _target_: hriml.training.tasks.QtcHmmTask
  name: qtc_hmm
qtc_hmm:
  preset: seed              # seed | strands: the HMM's pseudo-transitions and emissions (hriml.qsr.hmm.PRESETS)
  n_train_per_class: 175    # human-human chains per model (seed §III: 162-189)
  n_test_per_class: 25      # robot-human encounters per (side, timing) classified from the tracker (seed: 7 per side)
  baum_welch: {n_iter: null, tol: null}   # Baum-Welch stop; null = the preset's (max EM steps, relative gain)
  qtc:                      # QTC_C chains (hriml.qsr.qtc.qtc_states)
    rate_hz: 10.0           # both trajectories are sampled on this grid before QTC
    quantisation_threshold: 0.01   # m per step below which a move counts as stable (0)
    validate: true
    collapse: true
  # tracker: the people tracker's config (conf/people_tracker/default.yaml, the seed's keys), e.g.
  #   qtc_hmm.tracker.bayes_people_tracker.filter_type=EKF
  mocap_jitter_m: 0.002     # per-sample noise (m) of the human-human training data at 50 Hz: optical motion capture's
                            #   millimetres; null: the generator's 0.01 m, which makes the side symbols flicker
  corridor_clutter: true    # fixed leg-like clutter along the corridor walls (false positives of the laser)
  detectors: [leg_detector, upper_body_detector]
  decide_side_by: max_model  # max_model: the side of the most likely of the six models; sum: log-sum over each side
logger:
  experiment_name: hriml-qtc-hmm
  run_name: qtc-hmm-${qtc_hmm.preset}-s${seed}
hydra:
  run:
    dir: outputs/train/${now:%Y-%m-%d_%H-%M-%S}_qtc_hmm_s${seed}
