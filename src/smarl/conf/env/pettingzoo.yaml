# Bring your own env (smarl.envs.pettingzoo_adapter): any PettingZoo ParallelEnv with Box actions,
# B copies stepped in a Python loop (correct but not vectorised). Example:
#   smarl-run env=pettingzoo env.id=mpe2.simple_tag \
#     'env.kwargs={continuous_actions:true,max_cycles:25}' env.levels=[1,1,1,0]
defaults:
  - /schema/env/pettingzoo@_here_
  - _self_

name: pettingzoo
id: mpe2.simple_tag   # module (unversioned: newest _vN), "package.module:factory" or "registry:<id>"
kwargs:                  # passed to the factory
  continuous_actions: true
  max_cycles: 25
levels: []               # one per agent in possible_agents order; [] = all on level 0
teams: []                # one per agent; [] = every agent its own team
episode_length: 25       # our time limit; keep it <= the env's own (max_cycles)
