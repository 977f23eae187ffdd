# No experiment tracking (the run folder still holds config, checkpoints, metrics and figures).
enabled: false
experiment_name: null
tracking_uri: null
run_name: null
