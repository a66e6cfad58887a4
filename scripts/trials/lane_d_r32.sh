#!/bin/bash
# Lane D, round 32: Table 4.1/4.2's N = 4 row rerun (the predator_prey static group's alpha = 1
# runs, whose folders were lost with an earlier machine before `smarl-plot --diagnostics` wrote
# per-run rows), so that full_n4/ holds its diagnostics_runs.csv as full_n3/ and full_n5/ do.
# Seeds as arguments (two lanes may split them; each sweep folder its own):
#   cd /work/thesis-runs && nohup ./lane_d_r32.sh 0,1 >> laneD.log 2>&1 &
cd /work/main
SEEDS=${1:-0,1,2}
echo "=== Tables 4.1/4.2, N = 4, seeds $SEEDS $(date)"
nice -n 5 .venv/bin/smarl-run -m env=predator_prey algo=smarl schedule=static schedule.alpha=1.0 \
  seed=$SEEDS checkpoint_interval=25000 progress=false \
  hydra.sweep.dir=/work/thesis-runs/tables_4_1_4_2_n4/seeds_${SEEDS//,/_}
echo "=== lane D done $(date)"
