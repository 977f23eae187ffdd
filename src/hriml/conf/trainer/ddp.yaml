# Several processes on one or more machines through Lightning's DDP (e.g. under SLURM with the submitit launcher).
defaults:
  - default
accelerator: auto
devices: auto
strategy: ddp
num_nodes: 1
