# Exploration strategy ou (smarl.exploration; its dataclass holds the defaults).
defaults:
  - /schema/algo/exploration/ou@_here_
  - _self_
