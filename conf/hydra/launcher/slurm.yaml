# SLURM clusters through hydra's submitit launcher: `collocate simulate -m hydra/launcher=slurm ...`.
# Adjust partition, time and resources with overrides (hydra.launcher.partition=gpu ...).
defaults:
  - submitit_slurm

timeout_min: 120
cpus_per_task: 2
mem_gb: 8
tasks_per_node: 1
nodes: 1
partition: null
array_parallelism: 64
