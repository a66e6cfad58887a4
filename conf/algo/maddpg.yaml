# MADDPG (SPEC 2): per-agent actors, centralized critics that see all actions, no hierarchy.
defaults:
  - maddpg_schema
  - _self_

name: maddpg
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
