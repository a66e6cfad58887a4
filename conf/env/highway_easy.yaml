# Highway driving, easy (SPEC 5.4, thesis 5.1.2): obstacles centred in their lanes.
# Every key is a HighwayConfig field (src/smarl/envs/highway.py documents units and meaning).
defaults:
  - highway_schema
  - _self_

name: highway_easy
# The thesis author's simulator (SPEC 5.4): fixed heading, lateral speed 2 v tan(steering) / 4,
# y clamped to [1, 7], no edge crash, 2.375 x 1.1875 vehicles; its constants are env.author.*.
# "bicycle": the kinematic bicycle with off-road crashes (harder; constants env.bicycle.*).
dynamics: author
n_agents: 2               # learning vehicles; role 0 = the one furthest ahead (leader)
n_obstacles: 3            # obstacle vehicles, not trained
n_observed_obstacles: 3   # nearest obstacles in each observation
obstacle_offset: 0.0      # m, max lateral offset from the lane centre: 0 = centred (easy)
crash_penalty: -250.0     # reward of a vehicle that collides (bicycle: or leaves the road) (author's code)
action_mode: rate         # actions change acceleration/steering (author code); "direct" sets them
