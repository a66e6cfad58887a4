# Tune alpha and the learning rates on the mean final evaluation return (what smarl-run's Hydra
# app returns) with Optuna's TPE sampler (hydra-optuna-sweeper; pip install -e ".[sweep]"):
#   smarl-run -m hydra/sweeper=tune algo=smarl hydra.sweeper.n_trials=40
#   smarl-run -m hydra/sweeper=tune hydra/launcher=parallel ...   # n_jobs trials at a time
# schedule.alpha exists for schedule=static (the default); with another schedule tune its
# alpha_max instead: 'hydra.sweeper.params={schedule.alpha_max:"interval(0.0,1.0)"}'.
# Search spaces use Hydra's sweep syntax: interval(a,b), tag(log,interval(a,b)), choice(...).
defaults:
  - optuna
  - _self_

direction: maximize
study_name: smarl
storage: null          # e.g. sqlite:///tune.db to keep (and continue) a study
n_trials: 20
n_jobs: 2              # trials per batch, run by the launcher (in parallel with =parallel)
sampler:
  seed: 0              # a seeded sampler: the same sweep proposes the same trials
params:
  schedule.alpha: interval(0.0, 1.0)
  algo.actor_lr: tag(log, interval(1.0e-4, 1.0e-2))
  algo.critic_lr: tag(log, interval(1.0e-4, 1.0e-2))
