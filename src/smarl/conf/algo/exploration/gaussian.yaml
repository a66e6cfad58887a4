# Exploration strategy gaussian (smarl.exploration; its dataclass holds the defaults).
# An env's preset values for it, where it has any, come from conf/preset/exploration/gaussian/<env>.yaml
# (Hydra's "specializing configuration": a config chosen by two group choices, this strategy and
# the env); the command line still wins over them.
defaults:
  - /schema/algo/exploration/gaussian@_here_
  - optional /preset/exploration/gaussian@_here_: ${env}
  - _self_
