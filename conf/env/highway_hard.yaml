# Highway driving, hard (SPEC 5.4, thesis 5.1.2): obstacles at a random lateral offset in their lane.
# Every key is a HighwayConfig field (src/smarl/envs/highway.py documents units and meaning).
defaults:
  - highway_schema
  - _self_

name: highway_hard
# The thesis author's simulator (SPEC 5.4): fixed heading, lateral speed 2 v tan(steering) / 4,
# y clamped to [1, 7], no edge crash, 2.375 x 1.1875 vehicles; its constants are env.author.*.
# "bicycle": the kinematic bicycle with off-road crashes (harder; constants env.bicycle.*).
dynamics: author
n_agents: 2               # learning vehicles; role 0 = the one furthest ahead (leader)
n_obstacles: 3            # obstacle vehicles, not trained
n_observed_obstacles: 3   # nearest obstacles in each observation
# m, uniform in [-0.65, 0.65]: the most that keeps the bicycle's 1.2 m wide car in a 2.5 m
# lane (the author's code draws +-20 px = +-0.625 m; see docs/highway.md)
obstacle_offset: 0.65
crash_penalty: -250.0     # reward of a vehicle that collides (bicycle: or leaves the road) (author's code)
action_mode: rate         # actions change acceleration/steering (author code); "direct" sets them
