# Stackelberg quantity competition (SPEC 5.1). Closed-form targets are in summary.json.
defaults:
  - /schema/env/market@_here_
  - /preset/market@_global_  # the training settings this env needs
  - _self_

name: market
levels: [0, 1]      # a level per firm; the number of firms follows
demand: 120.0       # A
cost: 12.0          # c
q_max: null         # quantity at action +1 (action -1 = 0); null = demand - cost
reward_scale: null  # reward = profit / reward_scale; null = (demand - cost)^2 / 8
