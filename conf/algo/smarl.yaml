# SMARL (SPEC 3): MADDPG + hierarchy (policies see leaders' actions), response cascade and
# follower gradient g = g_p + s * n(g_f). The thesis runs alpha_over_m + unit; the exact
# Stackelberg gradient is follower_scale=alpha follower_norm=none with schedule static alpha 1.
defaults:
  - smarl_schema
  - _self_

name: smarl
actor_hidden: [64, 64]
critic_hidden: [64, 64]
activation: elu      # elu (smooth critics: exact equilibria) | relu (thesis) | silu | tanh
actor_lr: 1.0e-3
critic_lr: 1.0e-3
gamma: 0.95
tau: 0.01
grad_clip: 0.5
exploration: gaussian
noise_std: 0.3
noise_std_final: 0.1
noise_anneal: 0.5
follower_scale: alpha_over_m   # alpha_over_m (thesis eq. 4.2) | alpha
follower_norm: unit            # unit (thesis eq. 4.3) | cap (author's code) | none
