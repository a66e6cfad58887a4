# Highway driving, easy (SPEC 5.4, thesis 5.1.2): the thesis author's simulator (dynamics:
# author), obstacles centred in their lanes. Defaults: smarl.envs.highway.HighwayConfig (every
# key documented there; env.dynamics=bicycle is the harder variant with off-road crashes).
defaults:
  - /schema/env/highway_easy@_here_
  - /preset/highway@_global_  # the training settings this env needs
  - _self_
