# Parallel jobs on this machine (hydra-joblib-launcher; pip install -e ".[sweep]"):
#   smarl-run -m hydra/launcher=parallel seed=0,1,2,3 algo=maddpg,smarl
# Each job is its own process (loky) and trains single-threaded (torch_threads=1), so n_jobs
# is the number of cores the sweep uses. Raise it on a bigger machine:
#   hydra.launcher.n_jobs=8
defaults:
  - joblib
  - _self_

n_jobs: 2
prefer: processes
verbose: 0
