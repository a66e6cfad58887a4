#!/bin/bash
# round 25+: issue 35's adaptive alpha on keep_away (3 seeds; round 24's chain passed its run
# folder with an '=' that Hydra's override grammar refuses), then the particle reproduction's
# remaining groups (issue 34), after issue 33's SMARL row at the thesis's settings (row.sh, 1M
# steps); every step resumes from checkpoints
cd /work/sweep
while kill -0 19736 2>/dev/null; do sleep 30; done  # round 24's predator_prey linear s0, orphaned
echo "=== keep_away adaptive $(date)"
for s in 0 1 2; do
  d=/work/thesis-runs/keep_away/adaptive/$s
  [ -f $d/summary.json ] && continue
  if [ -d $d/checkpoints ]; then nice -n 10 .venv/bin/smarl-run resume=$d
  else nice -n 10 .venv/bin/smarl-run -m algo=smarl env=keep_away schedule=adaptive seed=$s \
         checkpoint_interval=25000 hydra.sweep.dir=/work/thesis-runs/keep_away/adaptive \
         hydra.sweep.subdir=$s; fi
done
echo "=== highway_row $(date)"  # issue 33 item 5: SMARL linear at the thesis's settings
nice -n 5 /work/thesis-runs/row.sh
for g in "predator_prey schedules" "predator_prey maddpg" "keep_away exact" "predator_prey exact"; do
  echo "=== $g $(date)"
  nice -n 10 .venv/bin/python scripts/thesis.py --runs /work/thesis-runs run --jobs 1 $g
done
