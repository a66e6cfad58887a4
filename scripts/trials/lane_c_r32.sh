#!/bin/bash
# Lane C, round 32: keep_away's adaptive alpha re-measured after 2a15b1d (no warm-up episodes),
# started once lane A's predator_prey schedules end, so that lane B goes on with the market.
# Lane B's own keep_away adaptive step then finds these runs finished (or held) and moves on.
#   cd /work/thesis-runs && nohup ./lane_c_r32.sh >> laneC.log 2>&1 &
cd /work/main
echo "=== keep_away adaptive, no warm-up episodes $(date)"
nice -n 5 .venv/bin/smarl-run -m algo=smarl env=keep_away schedule=adaptive seed=0,1,2 \
  checkpoint_interval=25000 progress=false hydra.sweep.dir=/work/thesis-runs/keep_away/adaptive_r32
echo "=== lane C done $(date)"
