# One SLURM job per sweep point (hydra-submitit-launcher; pip install -e ".[sweep]"):
#   smarl-run -m hydra/launcher=slurm hydra.launcher.partition=<partition> seed=0,1,2 ...
# A job trains single-threaded (torch_threads=1); 2 CPUs leave room for the env and logging.
# Anything else of submitit's SlurmQueueConf can be set as hydra.launcher.<key>=...
defaults:
  - submitit_slurm
  - _self_

timeout_min: 240
cpus_per_task: 2
mem_gb: 8
nodes: 1
tasks_per_node: 1
partition: null
array_parallelism: 64
submitit_folder: ${hydra.sweep.dir}/.submitit/%j
