# @package _global_
# Search the forecaster's recipe instead of guessing it: Optuna (TPE, seeded) over the learning rate, hidden
# size, dropout and Time2Vec size. The objective is each trial's best val/mpjpe_mm_1000 (the validation split;
# the test split is never seen by the search); a diverged trial scores +inf. Trials run one after another
# (n_jobs 1; a cluster: hydra/launcher=submitit_slurm with a larger hydra.sweeper.n_jobs).
#   hriml-train -m experiment=optuna_search                                   # synthetic data, 20 trials
#   hriml-train -m experiment=optuna_search data=cmu data.root=../shared/data/cmu hydra.sweeper.n_trials=40
#   the study's best: multirun/<time>/optimization_results.yaml
defaults:
  - override /hydra/sweeper: optuna

threads: 1
logger:
  experiment_name: optuna_search

hydra:
  mode: MULTIRUN
  sweeper:
    direction: minimize
    study_name: forecaster
    n_trials: 20
    n_jobs: 1
    sampler:
      seed: 0
    params:
      optim.lr: tag(log, interval(0.0005, 0.02))
      model.net.hidden_size: choice(24, 40, 64, 96)
      model.net.dropout: interval(0.0, 0.3)
      model.net.time2vec: choice(0, 32, 64)
  callbacks:
    mlflow_setup:
      _target_: hriml.training.tracking.MlflowSweepSetup
      experiment_name: ${logger.experiment_name}
      tracking_uri: ${logger.tracking_uri}
