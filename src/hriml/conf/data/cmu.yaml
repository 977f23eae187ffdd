# CMU Graphics Lab motion capture (mocap.cs.cmu.edu; cite it when publishing): ASF/AMC at 120 FPS read by
# hriml.data.asf_amc, plus BVH files of further trials (include_bvh). Point root at your copy:
#   hriml-train data=cmu data.root=../shared/data/cmu
_target_: hriml.data.datamodule.ForecastDataModule
source: cmu
root: ???              # a folder holding asfamc/<subject>/<subject>.asf + *.amc (searched recursively), and BVH files
include_bvh: true      # also read *.bvh (trials without an AMC; the same trial is read once, from its AMC)
joint_map: auto        # for the BVH files: auto (CC_Base or raw CMU), cc_base, cmu
check_units: true      # refuse arms outside 0.25-1.2 m (a wrong :units length or BVH scale)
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
# Split by subject and trial, never by window (val_trials / test_trials: "03_01"; val_subjects / test_subjects:
# "03"). Default here: test = subject 03 (walk on uneven terrain, 4 trials, 84 s: a person never trained on),
# val = trials 01_13 and 01_14 (subject 01, playground: climb, go under, jump down, 47 s); train = the rest
# (subject 01's other 11 trials and subject 07's walks). Quote the names: YAML reads 03_03 as a number.
# With all four keys null, the longest trial is test and the second longest val.
val_trials: ["01_13", "01_14"]
test_trials: null
val_subjects: null
test_subjects: ["03"]
