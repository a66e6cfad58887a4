# Highway driving, easy (SPEC 5.4, thesis 5.1.2): the thesis author's simulator (dynamics:
# author), obstacles centred in their lanes. Defaults: smarl.envs.highway.HighwayConfig (every
# key documented there; env.author.* in smarl.envs.highway_author.AuthorDynamics, e.g.
# env.author.slots_per_obstacle=1 env.author.obstacle_spawn_min=70 env.author.obstacle_spawn_max=100
# for the obstacles before issue 33; env.dynamics=bicycle is the harder variant with off-road
# crashes, env.bicycle.* in smarl.envs.highway_bicycle.BicycleDynamics).
defaults:
  - /schema/env/highway_easy@_here_
  - /preset/highway@_global_  # the training settings this env needs
  - _self_
