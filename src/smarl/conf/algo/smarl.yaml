# SMARL (SPEC 3): MADDPG + hierarchy (policies see leaders' actions), response cascade and
# follower gradient g = g_p + s * n(g_f). The thesis runs alpha_over_m + unit; the exact
# Stackelberg gradient is follower_scale=alpha follower_norm=none with schedule static alpha 1.
defaults:
  - /schema/algo/smarl@_here_
  - _self_

name: smarl
actor_hidden: [64, 64]
critic_hidden: [64, 64]
twin_critics: false  # clipped double-Q (TD3): two critics per role, bootstrap from the smaller
activation: elu      # elu (smooth critics: exact equilibria) | relu (thesis) | silu | tanh
actor_lr: 1.0e-3
critic_lr: 1.0e-3
lr_final: 1.0        # both lrs decay linearly to this fraction over the run; 1 = constant
gamma: 0.95
tau: 0.01
grad_clip: 0.5
actor_preact_reg: 1.0e-3   # + reg * mean(pre-tanh^2) in the actor loss (MADDPG authors' code)
exploration: gaussian   # gaussian | param_noise
noise_std: 0.3
noise_std_final: 0.1
noise_anneal: 0.5
param_noise_std: 0.2      # initial weight-noise sigma (thesis sec. 5.2)
param_noise_target: 0.2   # target RMS action distance between perturbed and clean policy
param_noise_adapt: 1.01   # sigma *= or /= this after every exploring step
param_noise_interval: 0   # exploring steps between new perturbations; 0 = one episode
param_noise_groups: 0     # independent perturbations over the env copies; 0 = one per copy
obs_norm: false           # running mean/std per role and feature, clipped (SPEC 6)
obs_norm_clip: 5.0
follower_scale: alpha_over_m   # alpha_over_m (thesis eq. 4.2) | alpha
follower_norm: unit            # unit (thesis eq. 4.3) | cap (author's code) | none
leader_lr_ratio: 1.0           # actor lr of level h = actor_lr * ratio^(H-1-h); 1 = one timescale
