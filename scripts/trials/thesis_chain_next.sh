#!/bin/bash
# round 28, lane B: issue 33 item 4's highway_hard SMARL linear at the recipe (seed 0; its base
# run is there), then issue 35's open runs (issue35.sh = scripts/trials/issue35_runs.sh), the
# market thesis-affine matrix's 19 open cells, the particle reproduction's remaining groups and
# Tables 4.1/4.2 at N = 3, 5 (issue 34). Every step resumes; lane A runs the SMARL thesis row.
cd /work/main
nice -n 5 bash scripts/highway_improve.sh /work/hw hard_smarl 0
echo "=== issue 35 $(date)"
bash /work/thesis-runs/issue35.sh
echo "=== market thesis-affine, the 19 open cells $(date)"  # about 30 minutes
nice -n 10 .venv/bin/python scripts/market_matrix.py results/market/thesis-affine \
  --structures 0,1 0,0,1 0,1,1 0,1,2 0,0,0,1 0,0,1,1 0,0,1,2 0,1,1,1 0,1,1,2 0,1,2,2 0,1,2,3 0,0,0,1,1 0,0,1,1,1 0,1,1,1,1 0,1,1,2,2 0,1,2,2,2 \
  --prices 120,12 60,20 1000,100 --seeds 0 1 2 --extra algo.follower_scale=alpha_over_m algo.follower_norm=unit
cd /work/sweep
for g in "predator_prey schedules" "predator_prey maddpg" "keep_away exact" "predator_prey exact"; do
  echo "=== $g $(date)"
  nice -n 10 .venv/bin/python scripts/thesis.py --runs /work/thesis-runs run --jobs 1 $g
done
echo "=== tables 4.1/4.2 $(date)"
cd /work/main
nice -n 10 .venv/bin/smarl-run -m env=predator_prey algo=smarl schedule=static schedule.alpha=1.0 \
  env.num_predators=2,4 seed=0,1,2 checkpoint_interval=25000 progress=false \
  hydra.sweep.dir=/work/thesis-runs/tables_4_1_4_2
