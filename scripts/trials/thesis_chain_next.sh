#!/bin/bash
# round 26: after keep_away's adaptive seed 0 (issue 35), issue 33's cost A/B (step 2 at 1024
# copies and one head, against the recipe's 512 copies and 3 heads, whose fits take 87% of a
# round), then issue 33's SMARL row at the thesis's settings and the particle reproduction's
# remaining groups (issue 34); every step resumes
cd /work/sweep
while kill -0 27756 2>/dev/null; do sleep 30; done  # keep_away adaptive seed 0, orphaned
d=/work/hw/easy_maddpg_s1 o=step2_c1024_e1
if [ ! -f $d/$o/summary.json ]; then
  echo "=== cost A/B $(date)"
  cd /work/main
  [ -f $d/$o/progress.pt ] || .venv/bin/python scripts/trials/redo_step.py $d entities_h16 $o rounds=12 copies=1024 ensemble=1 select=best
  OMP_NUM_THREADS=1 nice -n 10 .venv/bin/smarl-improve $d steps=2 head=entities horizon=16 gain_clip=250 rounds=12 copies=1024 ensemble=1 select=best out=$o >> $d.$o.log 2>&1
  out=results/highway/improve/easy_maddpg_s1_$o; mkdir -p $out && cp $d/$o/{rounds.csv,summary.json} $out/
  cd /work/sweep
fi
echo "=== highway_row $(date)"  # issue 33 item 5: SMARL linear at the thesis's settings
nice -n 5 /work/thesis-runs/row.sh
echo "=== issue 35 $(date)"
bash /work/thesis-runs/issue35.sh  # = scripts/trials/issue35_runs.sh; round 27: before the particle groups (a few hours; closes issue 35)
echo "=== market thesis-affine, the 19 open cells $(date)"  # about 30 minutes
(cd /work/main && nice -n 10 .venv/bin/python scripts/market_matrix.py results/market/thesis-affine \
  --structures 0,1 0,0,1 0,1,1 0,1,2 0,0,0,1 0,0,1,1 0,0,1,2 0,1,1,1 0,1,1,2 0,1,2,2 0,1,2,3 0,0,0,1,1 0,0,1,1,1 0,1,1,1,1 0,1,1,2,2 0,1,2,2,2 \
  --prices 120,12 60,20 1000,100 --seeds 0 1 2 --extra algo.follower_scale=alpha_over_m algo.follower_norm=unit)
for g in "predator_prey schedules" "predator_prey maddpg" "keep_away exact" "predator_prey exact"; do
  echo "=== $g $(date)"
  nice -n 10 .venv/bin/python scripts/thesis.py --runs /work/thesis-runs run --jobs 1 $g
done
