# hriml-replay: exported forecasters and the baselines in a simulated robot test of the seed (§IV-V).
#   hriml-replay 'models=[outputs/train/<run>/export/seq2seq_t2v64.onnx]'                  # Table 2
#   hriml-replay scenario=danger_enter 'models=[...]'                                     # Table 3
#   hriml-replay scenario=danger_exit 'models=[...]'                                      # Table 4
#   hriml-replay scenario=danger_enter_iso 'models=[...]'     # ISO/TS 15066 speed and separation rule
#   hriml-replay scenario=multihuman_perception scenario.pose3d_model=<pose3d.onnx>  # perception chain latency
#     (its own keys under scenario; models, baselines, reference, repetitions, variants are not used)
defaults:
  - _self_
  - scenario: hand_following

models: []              # forecasters: .onnx files from hriml-export (ONNX Runtime) or .ckpt files (PyTorch)
baselines: [zero_velocity, constant_velocity]
reference: zero_velocity  # the "pose prediction: no" row that improvements are measured against
constant_velocity_frames: 3  # frames of the least-squares velocity of the constant-velocity baseline
threads: 1              # intra-op threads of ONNX Runtime / torch (the robot's one core)
repetitions: null       # null: the scenario's (10 for hand following, 6 for the danger zone)
variants: null          # null: all the scenario's variants (speeds or planes), else a list of them
out_dir: null           # null: the run folder
figures: true
animate: false          # true: animations/<scenario>_<variant>.gif, the first repetition moving
mlflow: true            # log the tables and figures as a run of MLflow experiment "hriml-replay"
record: null            # an .mcap file: the first repetition's sensed joints, forecasts and robot commands of every
                        # predictor as ROS 2 messages (Foxglove opens it; hriml.sim.record); hand following, danger zone
from_recording: null    # such an .mcap (or a bag with its topics): run the predictors over its recorded frames and
                        # truth instead of the simulated rig's (one repetition; hriml.sim.recorded)

hydra:
  run:
    dir: outputs/replay/${now:%Y-%m-%d_%H-%M-%S}_${scenario.name}
  job:
    chdir: false
