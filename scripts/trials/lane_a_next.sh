#!/bin/bash
# The reproduction's lane A for the next session (issue 34): predator_prey's MADDPG row (Fig. 5.12,
# the GIF pair), the exact rows, then Tables 4.1/4.2 at N = 3, 5. Every step skips what is
# recorded in the committed results and resumes a cut-off run from its checkpoints.
#   mkdir -p /work/thesis-runs && cp scripts/trials/lane_a_next.sh /work/thesis-runs/
#   cd /work/thesis-runs && nohup ./lane_a_next.sh >> laneA.log 2>&1 &
# /work/sweep: a worktree of main with its own .venv (git worktree add --detach /work/sweep;
# bash scripts/setup.sh there), so that code changes in main do not reach running groups.
cd /work/sweep
for g in "predator_prey maddpg" "keep_away exact" "predator_prey exact"; do
  echo "=== $g $(date)"
  nice -n 5 .venv/bin/python scripts/thesis.py --runs /work/thesis-runs run --jobs 1 $g
done
echo "=== tables 4.1/4.2 $(date)"
nice -n 5 .venv/bin/smarl-run -m env=predator_prey algo=smarl schedule=static schedule.alpha=1.0 \
  env.num_predators=2,4 seed=0,1,2 checkpoint_interval=25000 progress=false \
  hydra.sweep.dir=/work/thesis-runs/tables_4_1_4_2
echo "=== lane A done $(date)"
