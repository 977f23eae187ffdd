# A downloaded copy of INHARD (Zenodo record 4003541; see data/README.md): hriml-train data=inhard data.root=<folder>
_target_: hriml.data.datamodule.ForecastDataModule
source: inhard
root: ???
joint_map: inhard
scale: null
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
val_subjects: [P13, P14]
test_subjects: [P15, P16]
