# Bayesian multi-sensor people tracker (seed 003 §II-E; hriml.perception.people_tracker).
# The seed's keys (filter_type, cv_noise_params, detectors.*.{topic, cartesian_noise_params,
# matching_algorithm}) with STRANDS bayes_people_tracker's default values (README / config/detectors.yaml:
# upper body 0.5 m, leg detector 0.2 m, both NNJPDA), plus the extra keys below. Load with
# hriml.perception.people_tracker.load_tracker_config(cfg) (with or without the top-level key).
bayes_people_tracker:
  filter_type: 'UKF'            # UKF | EKF
  cv_noise_params:              # std of the white acceleration noise of the CV model (m/s^2)
    x: 1.4
    y: 1.4
  std_limit: 1.0                # STRANDS isLost: delete when var(x) + var(y) > std_limit^2 (m)
  gate_probability: 0.99        # chi-square 2 dof: d^2 <= 9.21, bayestracking's gate 3.035
  creation:                     # STRANDS addDetectorModel defaults (per detector overridable)
    seq_size: 5                 # detections in the chain
    seq_time: 0.2               # max seconds between consecutive detections of the chain
    max_link_distance: null     # optional Euclidean limit (m) on top of the Mahalanobis gate
    max_pending_chains: 1000    # ours: creation chains kept at most (fewest detections dropped first)
  initial_std:                  # STRANDS MTRK::initialize (Cartesian)
    position: 0.2
    velocity: 1.0
    from_chain_noise: true      # ours: at least the variances implied by the chain (false = STRANDS)
  jpda:                         # bayestracking JPDA::getProbabilities / getMultiNNJPDA
    detection_probability: 0.8
    clutter_density: 0.2
    min_probability: 0.1
    max_cluster_tracks: 6       # ours: larger gate clusters fall back to greedy NN
    max_cluster_detections: 10
  ukf:                          # Merwe scaled sigma points; 1, 0, 3 - n = Julier / Bayes++
    alpha: 1.0
    beta: 0.0
    kappa: -1.0
  detectors:
    upper_body_detector:        # RGB-D upper body detector
      topic: '/upper_body_detector/bounding_box_centres'
      cartesian_noise_params:
        x: 0.5
        y: 0.5
      matching_algorithm: 'NNJPDA'
    leg_detector:               # laser leg detector
      topic: '/to_pose_array/leg_detector'
      cartesian_noise_params:
        x: 0.2
        y: 0.2
      matching_algorithm: 'NNJPDA'
