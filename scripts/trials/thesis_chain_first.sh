#!/bin/bash
# round 27: issue 33's SMARL s2 at the highway recipe first (beside SMARL s1 in queue_ladder3.sh,
# so that the ladder is judged this session), then chain_r26.sh's remaining steps resume.
cd /work/main
nice -n 5 bash scripts/highway_improve.sh /work/hw easy_smarl 2
cd /work/thesis-runs && bash ./chain_r26.sh  # = scripts/trials/thesis_chain_next.sh
