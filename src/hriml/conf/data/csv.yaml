# A user's CSV files: a timestamp column and <joint>_x, <joint>_y, <joint>_z columns (hriml.data.csv_loader).
_target_: hriml.data.datamodule.ForecastDataModule
source: csv
paths: ???
time_column: timestamp
units: m               # of the coordinates: m, cm, mm, in
time_units: s          # of the timestamps: s, ms, us, ns
max_gap_s: 1.0         # a longer step between two timestamps splits a file into segments (null: never split)
check_units: true      # refuse a median sample rate outside 1-1000 Hz or a median bone outside 0.004-6 m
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
val_files: null
test_files: null
