#!/bin/bash
# round 25+: the particle reproduction's remaining groups (issue 34), with issue 35's adaptive
# alpha on keep_away after keep_away's MADDPG group; every step resumes from checkpoints
cd /work/sweep
for g in "keep_away schedules" "keep_away maddpg"; do
  echo "=== $g $(date)"
  nice -n 10 .venv/bin/python scripts/thesis.py --runs /work/thesis-runs run --jobs 1 $g
done
echo "=== keep_away adaptive $(date)"
for s in 0 1 2; do
  d=/work/thesis-runs/keep_away/adaptive/seed=$s
  [ -f $d/summary.json ] && continue
  if [ -d $d ]; then nice -n 10 .venv/bin/smarl-run resume=$d
  else nice -n 10 .venv/bin/smarl-run algo=smarl env=keep_away schedule=adaptive seed=$s \
         checkpoint_interval=25000 hydra.run.dir=$d; fi
done
for g in "predator_prey schedules" "predator_prey maddpg" "keep_away exact" "predator_prey exact"; do
  echo "=== $g $(date)"
  nice -n 10 .venv/bin/python scripts/thesis.py --runs /work/thesis-runs run --jobs 1 $g
done
