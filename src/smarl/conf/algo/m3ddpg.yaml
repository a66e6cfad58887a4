# M3DDPG (SPEC 4; thesis sec. 2.2.2, eq. 2.9, 2.10): MADDPG whose actor loss and critic target
# evaluate the other agents' worst-case actions. Defaults: smarl.algos.m3ddpg.M3ddpgConfig.
defaults:
  - /schema/algo/m3ddpg@_here_
  - exploration: gaussian
  - _self_
