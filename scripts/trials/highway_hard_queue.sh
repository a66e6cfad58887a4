#!/bin/bash
# round 26+: after the highway_easy ladder (queue_ladder2.sh), issue 33 item 4's highway_hard
# rows at the recipe (recipe=rollout), MADDPG and SMARL linear, seed 0 each; resumable
cd /work/main
while pgrep -f "queue_ladder[23].sh" > /dev/null; do sleep 60; done
nice -n 5 bash scripts/highway_improve.sh /work/hw hard_maddpg 0 hard_smarl 0
