# A SLURM cluster through hydra-submitit-launcher: python -m bench.run -m hydra/launcher=slurm
# +experiment=fig2 hydra.launcher.partition=NAME. One job per run; the table's lock keeps the
# appends of all nodes serialized (results_dir must be on a shared file system with flock).
defaults:
  - submitit_slurm

timeout_min: 60
cpus_per_task: 1
mem_gb: 4
array_parallelism: 128
