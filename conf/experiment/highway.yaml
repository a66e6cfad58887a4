# @package _global_
# Highway training (SPEC 5.4, 6; thesis 5.1.2, Table 5.1), sized for a 2-core CPU:
#   smarl-run +experiment=highway algo=smarl env=highway_easy schedule=linear   # README curve
#   smarl-run +experiment=highway algo=maddpg                 # the baseline, on highway_easy
# Measured choices (README "Highway" has the runs behind them); command-line keys win.
defaults:
  - override /env: highway_easy
  - override /schedule: linear

total_steps: 80000        # ~13 min here (shared 2-core machine, ~60 updates/s)
num_envs: 16              # 16 copies: 240-step episodes, so a few hundred episodes in a run
batch_size: 256
buffer_size: 200000       # holds the whole run
warmup_steps: 5000        # random actions first: crashes and off-road episodes to learn from
updates_per_step: 0.5     # cheap 2 x 128 updates: twice the previous replay ratio
eval_interval: 5000
eval_episodes: 64         # 64 greedy episodes: with 16, one crash more or less moved the mean by 15
log_interval: 2000
checkpoint_interval: 10000  # keeps every 10k policy for smarl-eval (crash rate, speed per stage)
keep_checkpoints: 10

algo:
  # 2 x 128 instead of the thesis's 4 x 256: ~5x cheaper updates on this CPU (the thesis's
  # 4 x 256 gave 5-10 updates/s here), so a 13-minute run gets 37k updates instead of ~7k.
  actor_hidden: [128, 128]
  critic_hidden: [128, 128]
  activation: relu          # thesis
  actor_lr: 1.0e-4          # thesis
  critic_lr: 1.0e-3         # thesis
  # gamma 0.9 (thesis 0.99): the critics overestimate (their mean Q went above 0, although
  # every reward is <= 0, at gamma 0.99 and 0.95 with actor lr 3e-4, 1e-4 and 3e-5; with the
  # actor frozen Q converged to the right -180). A bias amplified by 1 / (1 - gamma) = 10 instead
  # of 20-100 kept Q within a few units of its true range; 10 steps = 2.5 s still covers
  # braking from 20 to 7 m/s (2.6 s at 5 m/s^2) and a lane change, and a crash (-250) still
  # dominates any 10-step speed reward (>= -10).
  gamma: 0.9
  tau: 0.005                # slower targets than the thesis's 0.01, for the same reason
  # Gaussian action noise 0.15 -> 0.02 over the first half. Steering is a rate (SPEC 5.4), so
  # action noise random-walks the steering angle: 0.3 (the previous setting) is 2.25 deg of
  # steering per step and drives off the road within seconds.
  exploration: gaussian
  noise_std: 0.15
  noise_std_final: 0.02
  noise_anneal: 0.5
  obs_norm: false           # the env scales observations to about [-1, 1]
