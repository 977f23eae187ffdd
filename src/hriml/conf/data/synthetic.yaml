# The embedded default: INHARD-like synthetic HRI motion (hriml.data.synthetic), generated at 120 FPS,
# resampled to the model's rate, split by subject. Seed §III: 15 FPS, 2 s in, 1 s out.
_target_: hriml.data.datamodule.ForecastDataModule
source: synthetic
fps: 15
past_s: 2.0
future_s: 1.0
layout: INHARD17
batch_size: 8
eval_batch_size: 256
train_stride: 1
train_phases: 1        # training split resampled at this many start times in [0, 1/fps): 8 for 120 -> 15 FPS
eval_stride: 5
num_workers: 0
observed: null         # null = clean inputs; {splits, distance_m, seed, rig}: the chosen splits' past windows are
                       # what the simulated thermal + depth rig sees (hriml.data.observed; experiment=replay_rig)
synthetic:
  n_subjects: 16
  sequences_per_subject: 6
  duration_s: 40.0
  generate_fps: 120.0
  seed: 0              # the data's seed; the run's `seed` only changes the model's initialisation and batches
  val_subjects: [S13, S14]
  test_subjects: [S15, S16]
