#!/bin/bash
# Lane B, round 32: predator_prey's schedules first job first (issue 34); then issue 35's
# re-measures after 2a15b1d (the implicit market matrix's deep structures, whose cells were
# dropped from newton/cases.csv: done cells are skipped; keep_away's adaptive alpha without
# warm-up episodes); then the market thesis-affine matrix's open cells. Start as lane A says.
cd /work/sweep
echo "=== predator_prey schedules $(date)"
nice -n 5 .venv/bin/python scripts/thesis.py --runs /work/thesis-runs run --jobs 1 predator_prey schedules
S="0,1 0,0,1 0,1,1 0,1,2 0,0,0,1 0,0,1,1 0,0,1,2 0,1,1,1 0,1,1,2 0,1,2,2 0,1,2,3 0,0,0,1,1 0,0,1,1,1 0,1,1,1,1 0,1,1,2,2 0,1,2,2,2"
cd /work/main
echo "=== market implicit + guard, the open cells $(date)"
nice -n 10 .venv/bin/python scripts/market_matrix.py results/market/implicit-vs-policy/newton \
  --structures $S --prices 120,12 --seeds 0 1 2 --extra algo.model.critic_head=mlp \
  algo.model.actor_head=mlp algo.follower_response=implicit algo.implicit_max_newton_step=0.1
echo "=== keep_away adaptive, no warm-up episodes $(date)"
nice -n 5 .venv/bin/smarl-run -m algo=smarl env=keep_away schedule=adaptive seed=0,1,2 \
  checkpoint_interval=25000 progress=false hydra.sweep.dir=/work/thesis-runs/keep_away/adaptive_r32
echo "=== market thesis-affine, the open cells $(date)"
nice -n 10 .venv/bin/python scripts/market_matrix.py results/market/thesis-affine --structures $S \
  --prices 120,12 60,20 1000,100 --seeds 0 1 2 --extra algo.follower_scale=alpha_over_m \
  algo.follower_norm=unit
echo "=== lane B done $(date)"
