#!/bin/bash
# Lane B, round 31 (issue 34): predator_prey's schedules group first job first (12 runs open:
# exp, log, step, sigmoid x 3 seeds), then the market thesis-affine matrix's open cells
# (cases.csv is the ledger: done cases are skipped). Start as lane_a_r31.sh says.
cd /work/sweep
echo "=== predator_prey schedules $(date)"
nice -n 5 .venv/bin/python scripts/thesis.py --runs /work/thesis-runs run --jobs 1 predator_prey schedules
S="0,1 0,0,1 0,1,1 0,1,2 0,0,0,1 0,0,1,1 0,0,1,2 0,1,1,1 0,1,1,2 0,1,2,2 0,1,2,3 0,0,0,1,1 0,0,1,1,1 0,1,1,1,1 0,1,1,2,2 0,1,2,2,2"
cd /work/main
echo "=== market thesis-affine, the open cells $(date)"
nice -n 10 .venv/bin/python scripts/market_matrix.py results/market/thesis-affine --structures $S \
  --prices 120,12 60,20 1000,100 --seeds 0 1 2 --extra algo.follower_scale=alpha_over_m algo.follower_norm=unit
echo "=== lane B done $(date)"
