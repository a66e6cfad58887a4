# highway_hard: the same noise as highway_easy.
defaults:
  - highway_easy@_here_
  - _self_
