# Exploration strategy param_noise (smarl.exploration; its dataclass holds the defaults).
defaults:
  - /schema/algo/exploration/param_noise@_here_
  - _self_
