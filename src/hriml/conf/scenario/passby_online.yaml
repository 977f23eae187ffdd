# A pass-by encounter classified online (seed 003 §III): a robot drives straight down a corridor, a person
# circumvents it; frame by frame, simulated leg + upper-body detectors -> people tracker -> QTC_C -> the six
# pass-by HMMs of hriml-train task=qtc_hmm. Reports how early (before the closest approach) the correct side is
# decided and the per-frame cost of tracking + QTC + HMM.
#   hriml-replay scenario=passby_online scenario.classifier=outputs/train/<qtc_hmm run>/qtc_hmm.npz
#   hriml-replay scenario=passby_online scenario.classifier=<run>/export/qtc_hmm.onnx   # the exported graph
#   hriml-replay scenario=passby_online                     # trains a small classifier first (about a minute)
kind: passby_online
name: passby_online
classifier: null        # qtc_hmm.npz (hriml-train task=qtc_hmm) or its .onnx (hriml-export); null: train one here
train_per_class: 60     # only with classifier=null: human-human chains per model
preset: seed            # only with classifier=null: HMM preset (seed | strands)
mocap_jitter_m: 0.01    # only with classifier=null: training-data noise; 1 cm, not task=qtc_hmm's 2 mm: models that
                        #   saw noise like the tracker's do not guess a side before the person moves (experiments/passby)
n_per_class: 10         # robot-human encounters per (side, timing)
seed: 0
decide_side_by: max_model   # max_model | sum (see hriml.training.qtc_hmm_task.side_of)
decision_margin: 2.3    # nats by which one side must lead the other to count as decided (likelihood ratio 10)
corridor_clutter: true
# QTC settings, tracker and detectors: taken from the classifier's run (its config.yaml) when there is one,
# so that chains are made as in training; these are used otherwise.
qtc: {rate_hz: 10.0, quantisation_threshold: 0.01, validate: true, collapse: true}
detectors: [leg_detector, upper_body_detector]
tracker: null           # null: conf/people_tracker/default.yaml
