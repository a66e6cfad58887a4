#!/bin/bash
# Lane A, round 31 (issue 34): the machine was new (the runs folder was lost), so Tables 4.1/4.2
# at N = 5 start over (N = 3's per-run means are committed in full_n3_n5/diagnostics_runs.csv),
# then predator_prey's schedules group last job first (lane B takes it first job first).
#   cp scripts/trials/lane_a_r31.sh /work/thesis-runs/ && cd /work/thesis-runs
#   nohup ./lane_a_r31.sh >> laneA.log 2>&1 &
cd /work/sweep
echo "=== tables 4.1/4.2 N = 5 $(date)"
nice -n 5 .venv/bin/smarl-run -m env=predator_prey algo=smarl schedule=static schedule.alpha=1.0 \
  env.num_predators=4 seed=0,1,2 checkpoint_interval=25000 progress=false \
  hydra.sweep.dir=/work/thesis-runs/tables_4_1_4_2_n5
echo "=== predator_prey schedules, reverse $(date)"
nice -n 5 .venv/bin/python scripts/thesis.py --runs /work/thesis-runs run --jobs 1 --reverse predator_prey schedules
echo "=== lane A done $(date)"
