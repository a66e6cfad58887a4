# alpha(p), p = env_steps / horizon (SPEC 3.4)
defaults:
  - /schema/schedule/exp@_here_
  - _self_

name: exp
alpha_max: 1.0   # multiplies the schedule's value
horizon: null    # T; null = the run's total_steps
