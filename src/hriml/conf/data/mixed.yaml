# Synthetic and real training motion together: every epoch draws a real_share of its training windows from the
# CMU training trials and the rest from the synthetic generator (weighted draws, resumable like every run);
# validation and test are CMU's, so the best checkpoint and the score are on real motion.
#   hriml-train data=mixed data.root=../shared/data/cmu data.real_share=0.5
defaults:
  - cmu
  - _self_

source: mixed
real_share: 0.5        # share of the training windows drawn from real motion (0 = synthetic only, 1 = real only)
synthetic:             # the generator's settings (as data=synthetic); its own val/test subjects are not used
  n_subjects: 16
  sequences_per_subject: 6
  duration_s: 40.0
  generate_fps: 120.0
  seed: 0
  val_subjects: [S13, S14]
  test_subjects: [S15, S16]
