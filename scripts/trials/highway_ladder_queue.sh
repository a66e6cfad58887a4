#!/bin/bash
# round 25+: issue 33's ladder at the recipe's step 2 (12 DAgger rounds of 512 copies, the mean
# of 3 heads, the best-validated fit kept); resumable at every round. Results are copied to
# results/highway/improve/<case>_s<seed>_<out>/.
cd /work/main
keys="head=entities horizon=16 gain_clip=250"
step2="rounds=12 copies=512 ensemble=3 select=best"
while kill -0 17469 2>/dev/null; do sleep 30; done  # the ensemble A/B (MADDPG s1), orphaned
copy() {  # case seed out
  d=/work/hw/${1}_s$2 out=results/highway/improve/${1}_s$2_$3
  mkdir -p $out && cp $d/$3/{rounds.csv,summary.json} $out/
}
copy easy_maddpg 1 entities_h16_c512_e3
# MADDPG s1: the A/B's 6 rounds continued to 12, the best of fits 7-12 kept
d=/work/hw/easy_maddpg_s1 o=entities_h16_c512_e3_r12_selectbest
if [ ! -f $d/$o/summary.json ]; then
  [ -f $d/$o/progress.pt ] || .venv/bin/python scripts/trials/extend_rounds.py $d entities_h16_c512_e3 12 select=best
  OMP_NUM_THREADS=1 nice -n 5 .venv/bin/smarl-improve $d steps=2 rounds=12 $keys copies=512 ensemble=3 select=best out=$o >> $d.$o.log 2>&1
fi
copy easy_maddpg 1 $o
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
redo easy_maddpg 0
# SMARL s1, s2: the whole recipe from their base runs (scripts/highway_improve.sh's default)
for s in 1 2; do nice -n 5 bash scripts/highway_improve.sh /work/hw easy_smarl $s; done
