#!/bin/bash
# issue 35's open runs (predator_prey implicit vs policy, SiLU critics, seed 0; the market matrix's
# seed 2 on both paths); each step resumes or skips what is done. Called by chain_r26.sh after the
# SMARL thesis row; chain_after.sh repeats it (then it skips everything).
cd /work/main
for path in policy implicit; do
  d=/work/thesis-runs/implicit/predator_prey/$path
  [ -f $d/summary.json ] && continue
  echo "=== predator_prey $path $(date)"
  extra=(); [ $path = implicit ] && extra=(algo.implicit_max_newton_step=0.1)
  if ls $d/checkpoints/*.pt > /dev/null 2>&1; then nice -n 10 .venv/bin/smarl-run resume=$d
  else nice -n 10 .venv/bin/smarl-run algo=smarl env=predator_prey schedule=linear \
         algo.model.critic_activation=silu algo.follower_response=$path "${extra[@]}" seed=0 \
         checkpoint_interval=25000 progress=false hydra.run.dir=$d; fi
done
m=results/market/implicit-vs-policy
echo "=== market seed 2 $(date)"
nice -n 10 .venv/bin/python scripts/market_matrix.py $m/policy --structures 0,1 0,0,1 0,1,1 0,1,2 0,0,0,1 0,0,1,1 0,0,1,2 0,1,1,1 0,1,1,2 0,1,2,2 0,1,2,3 0,0,0,1,1 0,0,1,1,1 0,1,1,1,1 0,1,1,2,2 0,1,2,2,2 --prices 120,12 --seeds 2 \
  --extra algo.model.critic_head=mlp algo.model.actor_head=mlp algo.follower_response=policy
nice -n 10 .venv/bin/python scripts/market_matrix.py $m/newton --structures 0,1 0,0,1 0,1,1 0,1,2 0,0,0,1 0,0,1,1 0,0,1,2 0,1,1,1 0,1,1,2 0,1,2,2 0,1,2,3 0,0,0,1,1 0,0,1,1,1 0,1,1,1,1 0,1,1,2,2 0,1,2,2,2 --prices 120,12 --seeds 2 \
  --extra algo.model.critic_head=mlp algo.model.actor_head=mlp algo.follower_response=implicit \
  algo.implicit_max_newton_step=0.1
