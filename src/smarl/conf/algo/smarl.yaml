# SMARL (SPEC 3): MADDPG + hierarchy (policies see leaders' actions), response cascade and
# follower gradient g = g_p + s * n(g_f). Defaults: smarl.algos.smarl.SmarlConfig (the thesis's
# alpha_over_m + unit); the exact Stackelberg gradient is +experiment=stackelberg_exact.
defaults:
  - /schema/algo/smarl@_here_
  - exploration: gaussian
  - _self_
