# A user's BVH files: hriml-evaluate ckpt=... data=bvh data.paths=[a.bvh,folder/] data.joint_map=cmu
_target_: hriml.data.datamodule.ForecastDataModule
source: bvh
paths: ???
joint_map: auto        # cmu (raw CMU), cc_base (CC_Base rig), pymo, inhard (Perception Neuron), auto
scale: null            # metres per BVH unit (null: the joint map's default)
check_units: true      # refuse arms outside 0.25-1.2 m (a wrong scale) or a Frame Time outside 1-1000 FPS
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
val_files: null        # to train on BVH files: the file stems held out for validation / test
test_files: null
