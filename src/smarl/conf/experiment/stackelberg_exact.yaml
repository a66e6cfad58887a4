# @package _global_
# SMARL with the exact Stackelberg gradient (SPEC 3.3): g = g_p + g_f, i.e. the total
# derivative of Q_i(x, a_L, a_i, a_F(a_i)). Use: smarl-run +experiment=stackelberg_exact
defaults:
  - override /algo: smarl
  - override /schedule: static

algo:
  follower_scale: alpha
  follower_norm: none
  lr_final: 0.1   # learning rates decay linearly to 0.1x: the last few percent of accuracy
schedule:
  alpha: 1.0

# 40k steps: the duopoly within 5% of (54, 27) for every seed tried. Deeper or wider hierarchies
# flatten the leader's objective (e.g. (108 - q0) q0 / 4 with three levels instead of / 2) and
# their followers' responses take longer to settle: with three or more firms use
# total_steps=80000 (measured within 5% on [0,1,2], [0,1,1], [0,0,1]; tests/test_market_e2e.py).
total_steps: 40000
