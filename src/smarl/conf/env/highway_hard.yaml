# Highway driving, hard (SPEC 5.4, thesis 5.1.2): as highway_easy, with obstacles at a random
# lateral offset inside their lane. Defaults: smarl.envs.highway.HighwayHardConfig.
defaults:
  - /schema/env/highway_hard@_here_
  - /preset/highway@_global_  # the training settings this env needs
  - _self_
