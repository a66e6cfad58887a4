# @package _global_
# SMARL with the exact Stackelberg gradient (SPEC 3.3): g = g_p + g_f, i.e. the total
# derivative of Q_i(x, a_L, a_i, a_F(a_i)). Use: smarl-run +experiment=stackelberg_exact
defaults:
  - override /algo: smarl
  - override /schedule: static

algo:
  follower_scale: alpha
  follower_norm: none
schedule:
  alpha: 1.0
