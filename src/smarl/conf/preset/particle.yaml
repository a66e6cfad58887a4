# @package _global_
# The particle envs (predator_prey, keep_away): the thesis's settings (Table 5.1, sec. 5.2; SPEC 6) sized to this 2-core CPU.
# Thesis -> here: 1-2M env steps -> 400k; ~25-50k updates of batch 1440 -> 10k of batch 1440, at
# the thesis's cadence (0.025 updates per env step, SPEC 6). Updates are the cost: 6-13 updates/s
# here on a loaded 2-core machine (smarl-bench throughput), so a run takes 15-30 minutes.
defaults:
  - override /algo/exploration: param_noise  # adaptive parameter noise, sigma 0.2 (thesis)
total_steps: 400000
num_envs: 64
batch_size: 1440          # thesis
buffer_size: 400000       # holds the whole run (thesis: 1e6)
warmup_steps: 14400
updates_per_step: 0.025   # thesis cadence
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
