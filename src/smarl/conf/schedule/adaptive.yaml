# alpha moved by the leader's training return (beyond the thesis; its sec. 6.2), window by
# window: raised after a window whose mean leader return beat the previous one, lowered after
# one that fell short (smarl.schedules.Adaptive).
defaults:
  - /schema/schedule/adaptive@_here_
  - _self_

name: adaptive
alpha_start: 0.0
window: 64
raise_by: 0.05
lower_by: 0.05
alpha_max: 1.0
horizon: null    # unused
