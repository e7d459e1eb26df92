# A SLURM cluster through Hydra's submitit launcher:
#   exorun -m hydra/launcher=slurm hydra.launcher.partition=<yours> user=p1,p2,p3 seed='range(20)'
# Each job is one session; point tracking.uri at a shared MLflow server (SQLite on a
# network file system is not safe for concurrent writers).
defaults:
  - submitit_slurm

timeout_min: 30
cpus_per_task: 1
mem_gb: 2
nodes: 1
tasks_per_node: 1
array_parallelism: 64
partition: null
