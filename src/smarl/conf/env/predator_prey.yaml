# Predator-prey (SPEC 5.2): MPE simple_tag physics, prey = leaders (level 0), predators = level 1.
defaults:
  - /schema/env/predator_prey@_here_
  - /preset/particle@_global_  # the training settings this env needs (thesis, sized)
  - _self_

name: predator_prey
num_prey: 1          # leaders, level 0
num_predators: 3     # followers, level 1 (shared reward)
num_obstacles: 2     # landmarks of size 0.2 that block movement
episode_length: 75   # steps, then truncation
reference: false     # true: mpe2's unmodified rewards/observations (parity test only)
dtype: float32
