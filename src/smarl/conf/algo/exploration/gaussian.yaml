# Exploration strategy gaussian (smarl.exploration; its dataclass holds the defaults).
defaults:
  - /schema/algo/exploration/gaussian@_here_
  - _self_
