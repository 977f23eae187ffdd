# Local parallel sweep: Hydra's joblib launcher, 2 jobs at a time (one per core of a 2-core machine; each job
# sets threads=1). For a cluster use hydra/launcher=submitit_slurm (or the Ray launcher) instead.
defaults:
  - joblib
n_jobs: 2
