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

# Deeper or wider hierarchies flatten the leader's objective (e.g. (108 - q0) q0 / 4 with three
# levels instead of / 2) and its followers' responses take longer to settle: 40k steps give the
# measured 5% accuracy on every structure we tried (README, tests/test_market_e2e.py).
total_steps: 40000
