#!/bin/bash
# round 27: issue 33's ladder. SMARL s0's step 2 finishes (pid 9663, orphaned), then SMARL s1 at
# the full recipe, then MADDPG s0's step 2 at the recipe. SMARL s2 runs beside it in the
# thesis chain (chain_r27.sh), which pauses the particle reproduction for it.
cd /work/main
keys="head=entities horizon=16 gain_clip=250"
step2="rounds=12 copies=512 ensemble=3 select=best"
while kill -0 9663 2>/dev/null; do sleep 30; done
copy() {  # case seed out
  d=/work/hw/${1}_s$2 out=results/highway/improve/${1}_s$2_$3
  mkdir -p $out && cp $d/$3/{rounds.csv,summary.json} $out/
}
copy easy_smarl 0 step2_recipe
nice -n 5 bash scripts/highway_improve.sh /work/hw easy_smarl 1
d=/work/hw/easy_maddpg_s0 o=step2_recipe
if [ ! -f $d/$o/summary.json ]; then
  [ -f $d/$o/progress.pt ] || .venv/bin/python scripts/trials/redo_step.py $d entities_h16 $o $step2
  OMP_NUM_THREADS=1 nice -n 5 .venv/bin/smarl-improve $d steps=2 $keys $step2 out=$o >> $d.$o.log 2>&1
fi
copy easy_maddpg 0 $o
