# A ROS 2 / ROS 1 recording: hriml-evaluate ckpt=... data=rosbag data.path=<bag> data.topics.poses=/skeleton
# (hriml.data.rosbag: a rosbag2 folder, a .db3 or .mcap file, or a ROS 1 .bag; no ROS install needed)
_target_: hriml.data.rosbag_datamodule.RosbagDataModule
source: rosbag
path: ???
paths: ["${..path}"]    # the bag, as hriml-evaluate's summary lists data files
topics:                # the topic map
  poses: /skeleton     # geometry_msgs/msg/PoseArray: one pose per joint of joint_order, metres, world frame (z up)
  detections:          # the people tracker's inputs (PoseArray or PoseStamped per detector; conf/people_tracker),
    upper_body_detector: /upper_body_detector/bounding_box_centres   # read by hriml.data.rosbag.read_detections,
    leg_detector: /to_pose_array/leg_detector                        # not used to evaluate a forecaster
bag_layout: UPPER8     # the joints of each PoseArray: a layout (INHARD17, UPPER8, KINECT25, MEDIAPIPE33, ...)
joint_order: null      # null: the layout's order; else its joint names in the order of the poses (others missing)
stamps: header         # header: each message's header.stamp (capture time); log: the bag's receive time
max_gap_s: 1.0         # a longer step between two stamps splits the recording into segments (null: never split)
check_units: true      # refuse a median rate outside 1-1000 Hz or a median bone outside 0.04-1 m (not metres)
fps: 15
past_s: 2.0
future_s: 1.0
layout: INHARD17       # the model's layout (hriml-evaluate sets it from the checkpoint); bag joints mapped by name
batch_size: 8
eval_batch_size: 256
train_stride: 1
train_phases: 1
eval_stride: 5
num_workers: 0
observed: null         # as in data=csv: the simulated rig's view of the chosen splits (hriml.data.observed)
val_files: null        # to train on bags: the bag stems held out for validation / test
test_files: null
