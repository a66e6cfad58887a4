# Highway driving, hard (SPEC 5.4, thesis 5.1.2): obstacles at a random lateral offset in their lane.
# Every key is a HighwayConfig field (src/smarl/envs/highway.py documents units and meaning).
defaults:
  - /schema/env/highway_hard@_here_
  - _self_

name: highway_hard
n_agents: 2               # learning vehicles; role 0 = the one furthest ahead (leader)
n_obstacles: 3            # obstacle vehicles, not trained
n_observed_obstacles: 3   # nearest obstacles in each observation
obstacle_offset: 0.65     # m, uniform in [-0.65, 0.65]: the most that keeps a 1.2 m wide car in a 2.5 m lane
crash_penalty: -250.0     # reward of a vehicle that collides or leaves the road (author's code)
action_mode: rate         # actions change acceleration/steering (author code); "direct" sets them
