#!/bin/bash
# Lane A, round 33: the implicit market matrix with the slope bound (algo.implicit_max_slope=5,
# docs/implicit.md: on the 4-level chain it took seed 1 from 90% to 15%, seed 0 from 2.31% to
# 0.77%), deep structures first; done cells are skipped, so an interrupted matrix continues.
# Then compare: python scripts/market_compare.py results/market/implicit-vs-policy/newton \
#   results/market/implicit-vs-policy/newton_slope5
#   mkdir -p /work/thesis-runs && cp scripts/trials/lane_*_r33.sh /work/thesis-runs/
#   cd /work/thesis-runs && nohup ./lane_a_r33.sh >> laneA.log 2>&1 &
cd /work/main
S="0,1,2,3 0,1,2 0,0,1,2 0,1,1,2 0,1,2,2 0,1,1,2,2 0,1,2,2,2 0,1 0,0,1 0,1,1 0,0,0,1 0,0,1,1 0,1,1,1 0,0,0,1,1 0,0,1,1,1 0,1,1,1,1"
echo "=== market implicit + guard + slope bound 5 $(date)"
nice -n 10 .venv/bin/python scripts/market_matrix.py results/market/implicit-vs-policy/newton_slope5 \
  --structures $S --prices 120,12 --seeds 0 1 2 --extra algo.model.critic_head=mlp \
  algo.model.actor_head=mlp algo.follower_response=implicit algo.implicit_max_newton_step=0.1 \
  algo.implicit_max_slope=5
echo "=== lane A done $(date)"
