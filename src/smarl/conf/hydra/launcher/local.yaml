# submitit's local executor: each sweep point runs as a submitit job in a subprocess on this
# machine, exactly as it would on SLURM (same pickling, folders and logs), without a cluster.
# Use it to check a sweep before sending it with hydra/launcher=slurm:
#   smarl-run -m hydra/launcher=local seed=0 total_steps=2000
defaults:
  - submitit_local
  - _self_

timeout_min: 60
cpus_per_task: 1
submitit_folder: ${hydra.sweep.dir}/.submitit/%j
