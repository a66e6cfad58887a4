# Highway driving, hard (SPEC 5.4, thesis 5.1.2): as highway_easy, with obstacles at a random
# lateral offset inside their lane, +-0.625 m (the author's +-20 px; env.obstacle_offset=0.65
# before issue 33). Defaults: smarl.envs.highway.HighwayHardConfig.
defaults:
  - /schema/env/highway_hard@_here_
  - /preset/highway@_global_  # the training settings this env needs
  - _self_
