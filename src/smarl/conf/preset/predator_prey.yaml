# @package _global_
# predator_prey: the thesis's particle-env settings (preset/particle.yaml).
defaults:
  - particle
