#!/bin/bash
# Lane A, round 32 (issue 34): predator_prey's schedules group last job first (lane B takes it
# first job first; recorded and finished runs are skipped), then whatever of lane B's list is
# left. Start from the runs folder:
#   mkdir -p /work/thesis-runs && cp scripts/trials/lane_*_r32.sh /work/thesis-runs/
#   cd /work/thesis-runs && nohup ./lane_a_r32.sh >> laneA.log 2>&1 &
cd /work/sweep
echo "=== predator_prey schedules, reverse $(date)"
nice -n 5 .venv/bin/python scripts/thesis.py --runs /work/thesis-runs run --jobs 1 --reverse predator_prey schedules
echo "=== lane A done $(date)"
