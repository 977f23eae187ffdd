# The whole perception chain of seed 002 (CNN -> Algorithm 1 -> actions -> Algorithm 2 tracker -> operators by
# T-pose) on rendered depth + thermal frames inside a multi-human task (seed §5.6), against the default
# noisy-truth perception; per-stage time per frame and the end-to-end latency from frame to robot command.
#   hriml-replay scenario=multihuman_perception scenario.pose3d_model=<pose3d.onnx or .ckpt>
#   hriml-replay scenario=multihuman_perception scenario.maps=ground_truth       # the oracle: no CNN
kind: multihuman_perception
name: multihuman_perception
task: safety_dynamic    # safety_static | safety_dynamic | autonomous | operator_nonoperator | multi_operator
seeds: [0, 1]
n_trajectories: 6       # safety tasks: robot trajectories per seed
n_blocks: 2             # collaboration tasks: blocks per seed
max_time_s: 120.0
perception_hz: 10.0
perception_noise_m: 0.02  # the reference run's noise (run_task's default perception)
pose3d_model: null      # .onnx from hriml-export (ONNX Runtime) or .ckpt from hriml-train task=pose3d
action_model: null      # action_classifier.pt of train_action; needed when the task has operators
maps: cnn               # cnn | ground_truth (the oracle: maps encoded from the rendered truth, no CNN)
operators: null         # preset operator count (seed §3.4); null: the task's (0, 0, 0, 1, 2)
threads: 1              # ONNX Runtime intra-op / torch threads
registration_s: 2.0     # T-pose registration before the task (only when the task has operators)
camera: {eye: [-1.5, 0.0, 0.5], target: [1.2, 0.0, 0.1], image_size: [455, 256], hfov_deg: 90.0}  # robot_base
tracker: {zeta_min: 0.2, tau: 60, motion_compensation: false}   # Algorithm 2 / Eq. 9, tau = 60 (seed §5.4); true: search lost people where their velocity took them (experiments/tracker)
association: {alpha_d: 0.3, paf_min: 0.05, order: depth}   # Algorithm 1
match_m: 0.5            # quality: a perceived person farther than this (mean joint distance) matches nobody
