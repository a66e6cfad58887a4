# MADDPG (SPEC 2): per-agent actors, centralized critics that see all actions, no hierarchy.
# Defaults: smarl.config.AlgoConfig (model, critic, learning rates); exploration: its group.
defaults:
  - /schema/algo/maddpg@_here_
  - exploration: gaussian
  - _self_
