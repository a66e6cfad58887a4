#!/bin/bash
# round 27: after SMARL s1's recipe (highway_improve.sh, pid 10953, orphaned from
# queue_ladder3.sh), issue 33 item 4's highway_hard rows at the recipe (MADDPG and SMARL linear,
# seed 0 each), then MADDPG s0's step 2 at the recipe (s0 passes already at a weaker variant,
# -88.5 on test seeds: this makes its row the recipe's like the others'). Resumable.
cd /work/main
keys="head=entities horizon=16 gain_clip=250"
step2="rounds=12 copies=512 ensemble=3 select=best"
while kill -0 10953 2>/dev/null; do sleep 30; done
nice -n 5 bash scripts/highway_improve.sh /work/hw hard_maddpg 0 hard_smarl 0
d=/work/hw/easy_maddpg_s0 o=step2_recipe
if [ ! -f $d/$o/summary.json ]; then
  [ -f $d/$o/progress.pt ] || .venv/bin/python scripts/trials/redo_step.py $d entities_h16 $o $step2
  OMP_NUM_THREADS=1 nice -n 5 .venv/bin/smarl-improve $d steps=2 $keys $step2 out=$o >> $d.$o.log 2>&1
fi
out=results/highway/improve/easy_maddpg_s0_$o
mkdir -p $out && cp $d/$o/{rounds.csv,summary.json} $out/
