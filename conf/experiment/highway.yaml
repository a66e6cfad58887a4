# @package _global_
# Highway training (SPEC 5.4, 6; thesis 5.1.2, Table 5.1), sized for a 2-core CPU:
#   smarl-run +experiment=highway algo=smarl env=highway_hard schedule=linear
#   smarl-run +experiment=highway algo=maddpg                 # the baseline, on highway_easy
# The networks, gamma, learning rates and tau are the thesis's; the batch (thesis 1440), the
# replay size (thesis 1e6) and the run length are ours: at batch 256 one SMARL update of the
# 4 x 256 networks takes ~50 ms on one core, so 80k env steps at 0.25 updates per step (20k
# updates) take about 20 minutes. Command-line choices (algo=, env=, schedule=, any key) win.
defaults:
  - override /env: highway_easy
  - override /schedule: linear

total_steps: 80000
num_envs: 16              # 16 copies: 240-step episodes, so a few hundred episodes in a run
batch_size: 256
buffer_size: 200000       # holds the whole run
warmup_steps: 5000        # random actions first: crashes and off-road episodes to learn from
updates_per_step: 0.25
eval_interval: 5000
eval_episodes: 16         # one greedy 240-step episode in each of 16 copies
log_interval: 2000

algo:
  actor_hidden: [256, 256, 256, 256]
  critic_hidden: [256, 256, 256, 256]
  activation: relu
  actor_lr: 1.0e-4
  critic_lr: 1.0e-3
  gamma: 0.99
  tau: 0.01
  # Exploration as measured for the README curve: Gaussian action noise 0.3 -> 0.05 over the
  # first half, raw observations (they are already scaled to about [-1, 1] by the env). The
  # thesis's adaptive parameter noise and observation normalisation are one override away:
  # algo.exploration=param_noise algo.obs_norm=true (not measured on the highway here).
  exploration: gaussian
  noise_std: 0.3
  noise_std_final: 0.05
  noise_anneal: 0.5
  obs_norm: false
