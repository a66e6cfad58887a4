# @package _global_
# The thesis's own training settings on the highway (thesis 5.1.2 and SPEC 6; issue 33 item 5),
# in place of the highway preset's CPU-sized ones (conf/preset/highway.yaml):
#   smarl-run +experiment=highway_thesis algo=maddpg env=highway_easy
#   smarl-run +experiment=highway_thesis algo=smarl env=highway_easy schedule=linear
# 25k updates of batch 1440 on 4 x 256 networks: hours on this 2-core CPU (resume=<run folder>
# continues a killed run), minutes with device=cuda. Command-line keys win.
defaults:
  - override /algo/exploration: param_noise   # the thesis's: initial std 0.2, target 0.2

total_steps: 1000000
batch_size: 1440
eval_interval: 50000
checkpoint_interval: 50000

algo:
  model:
    actor_hidden: [256, 256, 256, 256]
    critic_hidden: [256, 256, 256, 256]
  obs_norm: true
  critic:
    l2: 0.01    # the author's critic_l2_reg
