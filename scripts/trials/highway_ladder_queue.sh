#!/bin/bash
# round 28, lane A: after hard_maddpg_s0's recipe (smarl-improve, pid 22548, orphaned from
# queue_ladder4.sh), its results copied (highway_improve.sh again: the finished improvement only
# writes its summary), then issue 33 item 5's SMARL thesis row to 1M (row.sh, resumes), then
# issue 34's cheap highway groups (Figs 5.4, 5.7, 5.8: 2-4 min a run, only unrecorded runs run),
# then MADDPG s0's step 2 at the recipe (makes its easy row the recipe's like the others').
# highway_hard SMARL's recipe runs in lane B meanwhile. Resumable.
cd /work/main
keys="head=entities horizon=16 gain_clip=250"
step2="rounds=12 copies=512 ensemble=3 select=best"
while kill -0 22548 2>/dev/null; do sleep 30; done
nice -n 5 bash scripts/highway_improve.sh /work/hw hard_maddpg 0
echo "=== highway_row $(date)"
nice -n 5 /work/thesis-runs/row.sh >> /work/thesis-runs/row.log 2>&1
cd /work/sweep
for g in "highway_hard schedules" "highway_easy static" "highway_hard static"; do
  echo "=== $g $(date)"
  nice -n 5 .venv/bin/python scripts/thesis.py --runs /work/thesis-runs run --jobs 1 $g
done
cd /work/main
d=/work/hw/easy_maddpg_s0 o=step2_recipe
if [ ! -f $d/$o/summary.json ]; then
  [ -f $d/$o/progress.pt ] || .venv/bin/python scripts/trials/redo_step.py $d entities_h16 $o $step2
  OMP_NUM_THREADS=1 nice -n 5 .venv/bin/smarl-improve $d steps=2 $keys $step2 out=$o >> $d.$o.log 2>&1
fi
out=results/highway/improve/easy_maddpg_s0_$o
mkdir -p $out && cp $d/$o/{rounds.csv,summary.json} $out/
