# @package _global_
# keep_away: the thesis's particle-env settings (preset/particle.yaml).
defaults:
  - particle
