#!/bin/bash
# Lane B, round 33: the market thesis-affine matrix's open cells (19 of 144; done cells are
# skipped). Start as lane A says.
cd /work/main
S="0,1 0,0,1 0,1,1 0,1,2 0,0,0,1 0,0,1,1 0,0,1,2 0,1,1,1 0,1,1,2 0,1,2,2 0,1,2,3 0,0,0,1,1 0,0,1,1,1 0,1,1,1,1 0,1,1,2,2 0,1,2,2,2"
echo "=== market thesis-affine, the open cells $(date)"
nice -n 10 .venv/bin/python scripts/market_matrix.py results/market/thesis-affine --structures $S \
  --prices 120,12 60,20 1000,100 --seeds 0 1 2 --extra algo.follower_scale=alpha_over_m \
  algo.follower_norm=unit
echo "=== lane B done $(date)"
