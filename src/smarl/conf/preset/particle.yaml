# @package _global_
# The particle envs (predator_prey, keep_away): the thesis's settings (Table 5.1, sec. 5.2; SPEC 6) sized to this 2-core CPU.
# Thesis -> here: 1-2M env steps -> 300k; ~25-50k updates of batch 1440 -> 15k of batch 1440.
defaults:
  - override /algo/exploration: param_noise  # adaptive parameter noise, sigma 0.2 (thesis)
total_steps: 300000
num_envs: 64
batch_size: 1440          # thesis
buffer_size: 300000       # holds the whole run (thesis: 1e6)
warmup_steps: 14400
updates_per_step: 0.05
eval_interval: 25000
eval_episodes: 64
log_interval: 5000
checkpoint_interval: 50000

algo:
  model:
    actor_hidden: [128, 128]  # Table 5.1: 2 x 128, ReLU
    critic_hidden: [128, 128]
    activation: relu
  actor_lr: 1.0e-4          # thesis
  critic_lr: 1.0e-3         # thesis
  gamma: 0.99               # thesis
  tau: 0.01                 # thesis
  obs_norm: true            # running mean/std, clipped to +-5 (author's code)
