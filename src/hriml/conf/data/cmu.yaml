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
eval_stride: 5
num_workers: 0
observed: null         # null = clean inputs; {splits, distance_m, seed, rig}: the chosen splits' past windows are
                       # what the simulated thermal + depth rig sees (hriml.data.observed; experiment=replay_rig)
# Split by trial (or by subject: val_subjects/test_subjects, e.g. ["03"]), never by window. Default here:
# one trial held out per split, val = 03_03 (subject 03, walk on uneven terrain, 38 s) and test = 01_14
# (subject 01, playground: climb, jump down, dangle, 19 s). Quote the names: YAML reads 03_03 as a number.
# With all four keys null, the longest trial is test and the second longest val.
val_trials: ["03_03"]
test_trials: ["01_14"]
val_subjects: null
test_subjects: null
