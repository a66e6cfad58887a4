# OU noise on the highway: the Gaussian preset's annealed std (OU's theta stays its default).
defaults:
  - /preset/exploration/gaussian/highway_easy@_here_
  - _self_
