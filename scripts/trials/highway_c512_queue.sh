#!/bin/bash
# round 25+: issue 33's ladder at 512 copies a round for step 2 (step 1: the 128-copy
# entities_h16 run's), MADDPG s1 / s2 and SMARL linear s0-s2; resumable at every round
cd /work/main
keys="head=entities horizon=16 gain_clip=250"
c512() {  # case seed: redo step 2 of <case>_s<seed>/entities_h16 with copies=512, 6 rounds
  d=/work/hw/${1}_s$2
  [ -f $d/entities_h16_c512/summary.json ] && return
  [ -f $d/entities_h16/summary.json ] || nice -n 5 bash scripts/highway_improve.sh /work/hw $1 $2 -- $keys rounds=6 out=entities_h16
  [ -f $d/entities_h16_c512/progress.pt ] || .venv/bin/python scripts/trials/redo_step.py $d entities_h16 entities_h16_c512 copies=512
  OMP_NUM_THREADS=1 nice -n 5 .venv/bin/smarl-improve $d steps=2 rounds=6 $keys copies=512 out=entities_h16_c512 >> $d.entities_h16_c512.log 2>&1
  out=results/highway/improve/${1}_s$2_entities_h16_c512
  mkdir -p $out && cp $d/entities_h16_c512/{rounds.csv,summary.json} $out/
}
c512 easy_maddpg 1
c512 easy_maddpg 2
c512 easy_smarl 0
c512 easy_smarl 1
c512 easy_smarl 2
# then each seed's 512-copy step 2 continued to 12 rounds (MADDPG s0's is done)
for case in "easy_maddpg 1" "easy_maddpg 2" "easy_smarl 0" "easy_smarl 1" "easy_smarl 2"; do
  set -- $case
  d=/work/hw/${1}_s$2
  [ -f $d/entities_h16_c512_r12/summary.json ] && continue
  [ -f $d/entities_h16_c512_r12/progress.pt ] || .venv/bin/python scripts/trials/extend_rounds.py $d entities_h16_c512 12
  OMP_NUM_THREADS=1 nice -n 5 .venv/bin/smarl-improve $d steps=2 rounds=12 $keys copies=512 out=entities_h16_c512_r12 >> $d.entities_h16_c512_r12.log 2>&1
  out=results/highway/improve/${1}_s$2_entities_h16_c512_r12
  mkdir -p $out && cp $d/entities_h16_c512_r12/{rounds.csv,summary.json} $out/
done
