#!/bin/bash
# Lane B for the next session: issue 35's market matrix, seed 2 on both paths (cases.csv is the
# ledger: done cases are skipped), then issue 34's predator_prey schedules group (14 runs) and
# the market thesis-affine matrix's 19 open cells. Copy and start as lane_a_next.sh says.
cd /work/main
S="0,1 0,0,1 0,1,1 0,1,2 0,0,0,1 0,0,1,1 0,0,1,2 0,1,1,1 0,1,1,2 0,1,2,2 0,1,2,3 0,0,0,1,1 0,0,1,1,1 0,1,1,1,1 0,1,1,2,2 0,1,2,2,2"
m=results/market/implicit-vs-policy
echo "=== market seed 2 $(date)"
nice -n 10 .venv/bin/python scripts/market_matrix.py $m/policy --structures $S --prices 120,12 --seeds 2 \
  --extra algo.model.critic_head=mlp algo.model.actor_head=mlp algo.follower_response=policy
nice -n 10 .venv/bin/python scripts/market_matrix.py $m/newton --structures $S --prices 120,12 --seeds 2 \
  --extra algo.model.critic_head=mlp algo.model.actor_head=mlp algo.follower_response=implicit \
  algo.implicit_max_newton_step=0.1
cd /work/sweep
echo "=== predator_prey schedules $(date)"
nice -n 10 .venv/bin/python scripts/thesis.py --runs /work/thesis-runs run --jobs 1 predator_prey schedules
cd /work/main
echo "=== market thesis-affine, the 19 open cells $(date)"
nice -n 10 .venv/bin/python scripts/market_matrix.py results/market/thesis-affine --structures $S \
  --prices 120,12 60,20 1000,100 --seeds 0 1 2 --extra algo.follower_scale=alpha_over_m algo.follower_norm=unit
echo "=== lane B done $(date)"
