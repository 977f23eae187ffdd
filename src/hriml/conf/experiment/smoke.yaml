# @package _global_
# A tiny run for tests and first looks: few steps, small synthetic data set.
trainer:
  max_steps: 40
  val_check_interval: 20
data:
  synthetic:
    n_subjects: 5
    sequences_per_subject: 1
    duration_s: 20.0
    val_subjects: [S04]
    test_subjects: [S05]
