#!/bin/bash
# issue 33 item 5: the thesis's own settings on highway_easy, one run per algorithm, resumable.
cd /work/sweep
for algo in maddpg smarl; do
  dir=/work/thesis-runs/highway_row/${algo}_s0
  extra=(); [ $algo = smarl ] && extra=(schedule=linear)
  [ -f $dir/summary.json ] && continue
  echo "=== $algo $(date)"
  if ls $dir/checkpoints/*.pt > /dev/null 2>&1; then
    nice -n 10 .venv/bin/smarl-run resume=$dir
  else
    nice -n 10 .venv/bin/smarl-run +experiment=highway_thesis algo=$algo env=highway_easy "${extra[@]}" seed=0 progress=false hydra.run.dir=$dir
  fi
done
