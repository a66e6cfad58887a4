# @package _global_
# The harder highway variant: a kinematic bicycle in which leaving the road is a crash
# (env.dynamics=bicycle), with the stabilisers measured on it (docs/highway-bicycle.md,
# items 1-8). Not the thesis's environment (SPEC 5.4):
#   smarl-run +experiment=highway_bicycle algo=smarl schedule=linear
# Command-line keys win.
defaults:
  - override /env: highway_easy
  - override /schedule: linear
  - override /algo/exploration: gaussian

total_steps: 100000       # ~12 min here (2 runs side by side on the 2-core machine)
num_envs: 16              # 16 copies: 240-step episodes, so several hundred episodes in a run
batch_size: 256
buffer_size: 200000       # holds the whole run
warmup_steps: 5000        # no updates for the first 5000 steps ...
# ... acting with the untrained policies and their noise: uniform random actions steer off
# the road within 2 steps (half the warm-up rows were crashes, every moving state looked lethal)
warmup_actions: policy
updates_per_step: 0.5     # cheap 2 x 128 updates: 47.5k of them
# Replay rows of 5 steps along each vehicle (smarl/nstep.py): the speed rewards of 5 steps
# in one target, and a critic's bias re-enters its targets discounted by gamma^5 (item 3).
n_step: 5
eval_interval: 5000
eval_episodes: 64         # 64 greedy episodes: with 16, one crash more or less moved the mean by 15
log_interval: 2000
checkpoint_interval: 10000  # keeps every 10k policy for smarl-eval / smarl-diagnose
keep_checkpoints: 15

env:
  dynamics: bicycle
  # Actions set acceleration and steering (highway-env's ContinuousAction; our option). With
  # the author's rates (action_mode: rate) every run so far learnt to stand still: once the
  # acceleration state is at -5 m/s^2, no action noise brings it back above 0 (log item 5).
  action_mode: direct
  # The own heading in the observation (our option; SPEC 5.4's velocity shows it only as
  # vy = v sin(heading), nearly nothing at low speed, where lane keeping starts).
  observe_heading: true

algo:
  # 2 x 128 instead of the thesis's 4 x 256: ~5x cheaper updates on this CPU (the thesis's
  # 4 x 256 gave 5-10 updates/s here).
  model:
    actor_hidden: [128, 128]
    critic_hidden: [128, 128]
    activation: relu          # thesis
  actor_lr: 1.0e-4          # thesis
  critic_lr: 1.0e-3         # thesis
  # gamma 0.99 (thesis). Rewards are <= 0 and a crash (-250) ends the episode, so in the
  # discounted objective standing still is worth -1/(1-gamma), a crash -250 and driving
  # safely at v m/s -(1 - v/20)/(1-gamma). At 0.99 every run so far learnt to stand still
  # (log item 5); 0.997 and 0.999 left that plateau and learnt to crash on purpose instead
  # (items 6, 7): open, see README "Highway".
  gamma: 0.99
  tau: 0.01                 # thesis
  # TD3's target policy smoothing against actors exploiting narrow critic peaks; one critic
  # per role (clipped double-Q's minimum was a bias amplified to -90 here, item 2).
  critic:
    target_noise: 0.2
    twin: false
    # Q' clipped to the range the rewards allow (<= 0): a follower critic extrapolated to
    # +25,000 on states it never trains on, and the leader bootstrapped from it (item 4).
    bound_bootstrap: true
  # Gaussian action noise 0.15 -> 0.02 over the first half, a tenth of it on the steering
  # (also for the target smoothing): 0.15 is 4.5 deg of steering, whose heading random walk
  # leaves a 0.65 m margin to the road edge within a second at 10 m/s.
  exploration:
    std: 0.15
    std_final: 0.02
    anneal: 0.5
  noise_scale: [1.0, 0.1]   # acceleration, steering
  obs_norm: false           # the env scales observations to about [-1, 1]
