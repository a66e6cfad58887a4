# After training, improve the run's actors (smarl.improve, beyond the thesis): every 8 steps
# each role picks a constant action or its base policy by 24 steps of real return from copies
# of the env's state, distilled into a per-role learner by DAgger on the states it drives into.
# Keys: smarl.improve.ImproveConfig (each documented there); lists give one value per step.
# The highway recipe (docs/highway.md): 2 steps, 6 rounds of 128 copies and then 12 of 512
# with the mean of 3 heads a role, each step keeping its best-validated fit. It costs far
# more than the training: about 1.5 hours on highway_easy here beside a second job (step 2's
# rounds about 5.5 minutes each), 30x the 200k steps of training.
#   smarl-run algo=smarl env=highway_easy schedule=linear improve=rollout
#   smarl-run algo=maddpg env=highway_easy improve=rollout improve.steps=1 improve.rounds=6 \
#       improve.copies=128 improve.ensemble=1     # step 1 alone (one value per key and step)
defaults:
  - /schema/improve/rollout@_here_
  - _self_

steps: 2
rounds: [6, 12]
copies: [128, 512]
ensemble: [1, 3]
select: best
out: improve
