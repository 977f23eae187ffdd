models: []
baselines:
- zero_velocity
- constant_velocity
reference: zero_velocity
constant_velocity_frames: 3
threads: 1
repetitions: null
variants: null
out_dir: experiments/perception_loop/multi_operator_oracle
figures: true
mlflow: true
scenario:
  kind: multihuman_perception
  name: multihuman_perception
  task: multi_operator
  seeds:
  - 0
  - 1
  n_trajectories: 6
  n_blocks: 2
  max_time_s: 120.0
  perception_hz: 10.0
  perception_noise_m: 0.02
  pose3d_model: null
  action_model: outputs/train/action_default/action_classifier.pt
  maps: ground_truth
  operators: null
  threads: 1
  registration_s: 2.0
  camera:
    eye:
    - -1.5
    - 0.0
    - 0.5
    target:
    - 1.2
    - 0.0
    - 0.1
    image_size:
    - 455
    - 256
    hfov_deg: 90.0
  tracker:
    zeta_min: 0.2
    tau: 60
  association:
    alpha_d: 0.3
    paf_min: 0.05
    order: depth
  match_m: 0.5
