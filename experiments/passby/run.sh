#!/usr/bin/env bash
# Regenerates experiments/passby/ (the pass-by experiment of seed 003 §III): about 10 min on 2 CPU cores.
#   bash experiments/passby/run.sh            # everything
#   bash experiments/passby/run.sh collect    # only rebuild the tables from the runs in outputs/train/passby
# Runs (outputs/train/passby/<name>): the default (hriml-train task=qtc_hmm), its ONNX export, the online replay
# with the NumPy classifier and with the exported graph, and the ablations listed in VARIANTS below.
set -euo pipefail
cd "$(dirname "$0")/../.."
export OMP_NUM_THREADS=1
R=outputs/train/passby
declare -A VARIANTS=(
  [preset_strands]="qtc_hmm.preset=strands"
  [quantisation_0]="qtc_hmm.qtc.quantisation_threshold=0.0"
  [quantisation_0.02]="qtc_hmm.qtc.quantisation_threshold=0.02"
  [quantisation_0.05]="qtc_hmm.qtc.quantisation_threshold=0.05"
  [tracker_NN]="qtc_hmm.tracker.bayes_people_tracker.detectors.leg_detector.matching_algorithm=NN qtc_hmm.tracker.bayes_people_tracker.detectors.upper_body_detector.matching_algorithm=NN"
  [legs_only]="qtc_hmm.detectors=[leg_detector]"
  [mocap_jitter_0.01]="qtc_hmm.mocap_jitter_m=0.01"
)
if [[ "${1:-}" != "collect" ]]; then
  [[ -f $R/default/qtc_hmm.npz ]] || hriml-train task=qtc_hmm hydra.run.dir=$R/default
  hriml-export ckpt=$R/default/qtc_hmm.npz
  hriml-replay scenario=passby_online scenario.classifier=$R/default/qtc_hmm.npz scenario.n_per_class=25 \
    hydra.run.dir=$R/online
  hriml-replay scenario=passby_online scenario.classifier=$R/default/export/qtc_hmm.onnx scenario.n_per_class=5 \
    hydra.run.dir=$R/online_onnx
  for name in "${!VARIANTS[@]}"; do
    [[ -f $R/$name/metrics.json ]] || hriml-train task=qtc_hmm ${VARIANTS[$name]} hydra.run.dir=$R/$name
  done
fi
if [[ "${1:-}" != "collect" ]]; then  # online with the classifier trained on noisier (1 cm) human-human data
  hriml-replay scenario=passby_online scenario.classifier=$R/mocap_jitter_0.01/qtc_hmm.npz scenario.n_per_class=25 \
    hydra.run.dir=$R/online_jitter_0.01
fi
python experiments/passby/collect.py "$R" experiments/passby
