# @package _global_
# The highway envs (highway_easy, highway_hard) in the author's dynamics (SPEC 5.4): the thesis's
# cadence (SPEC 6: many env steps per update), sized to this 2-core CPU (~2-4 minutes a run here):
#   smarl-run algo=smarl env=highway_hard schedule=linear    # the design card's command
#   smarl-run algo=maddpg env=highway_easy                   # the baseline
#   smarl-run algo=maddpg env=highway_easy improve=rollout   # then smarl-improve: the learners
#                                   that pass the obstacles (conf/improve/rollout.yaml; ~1.5 h here)
# docs/highway.md has the ladder these settings were measured on, and which of the bicycle
# variant's stabilisers (docs/highway-bicycle.md; +experiment=highway_bicycle) left and why.
total_steps: 200000
num_envs: 64              # env steps are cheap, updates are the cost
# Thesis cadence: 0.025 updates per env step (6 updates per 240-step episode), i.e. 40 env
# samples per update; batch 512 instead of the thesis's 1440 (~3x cheaper updates here).
updates_per_step: 0.025
batch_size: 512
buffer_size: 1000000      # thesis; holds the whole run
warmup_steps: 10000       # uniform random actions: no road edge to crash into any more
eval_interval: 25000
eval_episodes: 64         # 64 greedy episodes per evaluation
log_interval: 5000
checkpoint_interval: 50000  # keeps every 50k policy for smarl-eval / smarl-diagnose
keep_checkpoints: 4

env:
  # Actions set acceleration and steering (highway-env's ContinuousAction; our option). With
  # the author's rates every highway_easy run stood still by 50k steps (docs/highway.md): a
  # car braking at -5 m/s^2 at 0 m/s needs many steps of positive actions to move again.
  action_mode: direct

algo:
  model:
    # 2 x 128 instead of the thesis's 4 x 256: ~5x cheaper updates on this CPU.
    actor_hidden: [128, 128]
    critic_hidden: [128, 128]
    activation: relu        # thesis
  actor_lr: 1.0e-4          # thesis
  critic_lr: 1.0e-3         # thesis
  gamma: 0.99               # thesis (0.995 was worse, docs/highway.md)
  tau: 0.01                 # thesis
  # Exploration: the algo group's default strategy (gaussian) with this preset's noise,
  # 0.15 -> 0.02 over the first half (the thesis's param_noise did not do better and its
  # adaptation made updates ~5x slower here, docs/highway.md). Those values live in
  # conf/preset/exploration/<strategy>/highway_*.yaml, chosen with the strategy, so that
  # algo/exploration=gaussian|ou|param_noise all compose with this preset.
