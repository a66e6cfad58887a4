#!/bin/bash
# round 26: issue 33's ladder at the recipe's step 2, MADDPG s0 (already -90.9 at 512 copies,
# 12 rounds, one head) moved last; resumable at every round. Results are copied to
# results/highway/improve/<case>_s<seed>_<out>/.
cd /work/main
keys="head=entities horizon=16 gain_clip=250"
step2="rounds=12 copies=512 ensemble=3 select=best"
while kill -0 27757 2>/dev/null; do sleep 30; done  # MADDPG s1's 12 rounds, orphaned
copy() {  # case seed out
  d=/work/hw/${1}_s$2 out=results/highway/improve/${1}_s$2_$3
  mkdir -p $out && cp $d/$3/{rounds.csv,summary.json} $out/
}
o=entities_h16_c512_e3_r12_selectbest
[ -f /work/hw/easy_maddpg_s1/$o/summary.json ] && copy easy_maddpg 1 $o
redo() {  # case seed: step 2 of <case>_s<seed>/entities_h16 redone at the recipe's step 2
  d=/work/hw/${1}_s$2 o=step2_recipe
  if [ ! -f $d/$o/summary.json ]; then
    [ -f $d/$o/progress.pt ] || .venv/bin/python scripts/trials/redo_step.py $d entities_h16 $o $step2
    OMP_NUM_THREADS=1 nice -n 5 .venv/bin/smarl-improve $d steps=2 $keys $step2 out=$o >> $d.$o.log 2>&1
  fi
  copy $1 $2 $o
}
redo easy_maddpg 2
redo easy_smarl 0
# SMARL s1, s2: the whole recipe from their base runs (scripts/highway_improve.sh's default)
for s in 1 2; do nice -n 5 bash scripts/highway_improve.sh /work/hw easy_smarl $s; done
redo easy_maddpg 0
