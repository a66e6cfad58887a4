# Keep-away (SPEC 5.3): MPE simple_push physics, the lone agent leads (level 0), adversaries follow.
defaults:
  - /schema/env/keep_away@_here_
  - /preset/particle@_global_  # the training settings this env needs (thesis, sized)
  - _self_

name: keep_away
num_adversaries: 2   # followers, level 1 (rewards not shared)
num_landmarks: 2     # one of them is the target each episode
episode_length: 75   # steps, then truncation
reference: false     # true: mpe2's unmodified observations (parity test only; 2 landmarks)
dtype: float32
