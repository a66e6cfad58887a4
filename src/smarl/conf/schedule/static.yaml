# A constant alpha (SPEC 3.4). Only SMARL reads the schedule.
defaults:
  - /schema/schedule/static@_here_
  - _self_

name: static
alpha: 1.0
alpha_max: 1.0
horizon: null
