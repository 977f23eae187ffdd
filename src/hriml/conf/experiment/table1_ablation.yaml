# @package _global_
# Seed Table 1: every modification step of the Seq2Seq forecaster plus the beam-search row, and the non-recurrent
# siMLPe baseline (not in the seed; the seed's recipe, lr 0.005, for every row), 3 seeds each.
#   hriml-train -m experiment=table1_ablation            # local, 2 jobs at a time (joblib)
#   hriml-train -m experiment=table1_ablation hydra/launcher=submitit_slurm hydra.launcher.partition=...  # SLURM
#   hriml-table1 multirun/<sweep folder>                  # -> experiments/table1/results.{csv,md}
# Hidden sizes keep the ratios of the paper's "Number of GRUs" column, scaled by 1/20 (see model/*.yaml).
defaults:
  - override /hydra/launcher: local

threads: 1
logger:
  experiment_name: table1_ablation

hydra:
  mode: MULTIRUN
  sweeper:
    params:
      model: seq2seq_base,seq2seq_rc,seq2seq_rc_bi,seq2seq_am_rc_bi,seq2seq_t2v32,seq2seq_t2v64,seq2seq_t2v128,seq2seq_beam,simlpe
      seed: 0,1,2
  callbacks:
    mlflow_setup:
      _target_: hriml.training.tracking.MlflowSweepSetup
      experiment_name: ${logger.experiment_name}
      tracking_uri: ${logger.tracking_uri}
