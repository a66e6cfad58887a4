#!/bin/bash
# after chain_r26.sh: issue 35's open runs (predator_prey, implicit with the Newton guard
# against the policy path, SiLU critics for both, seed 0; the market matrix's seed 2 on both
# paths), then issue 34's Tables 4.1/4.2 at N = 3 and 5; every step resumes
while pgrep -f "chain_r2[67].sh" > /dev/null; do sleep 60; done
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
echo "=== tables 4.1/4.2 $(date)"
nice -n 10 .venv/bin/smarl-run -m env=predator_prey algo=smarl schedule=static schedule.alpha=1.0 \
  env.num_predators=2,4 seed=0,1,2 checkpoint_interval=25000 progress=false \
  hydra.sweep.dir=/work/thesis-runs/tables_4_1_4_2
