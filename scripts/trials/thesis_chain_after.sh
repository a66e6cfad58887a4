#!/bin/bash
# after chain_r26.sh: issue 35's open runs (predator_prey, implicit with the Newton guard
# against the policy path, SiLU critics for both, seed 0; the market matrix's seed 2 on both
# paths), then issue 34's Tables 4.1/4.2 at N = 3 and 5; every step resumes
while pgrep -f "chain_r2[67].sh" > /dev/null; do sleep 60; done
cd /work/main
bash /work/thesis-runs/issue35.sh  # = scripts/trials/issue35_runs.sh (done by then: it skips)
echo "=== tables 4.1/4.2 $(date)"
nice -n 10 .venv/bin/smarl-run -m env=predator_prey algo=smarl schedule=static schedule.alpha=1.0 \
  env.num_predators=2,4 seed=0,1,2 checkpoint_interval=25000 progress=false \
  hydra.sweep.dir=/work/thesis-runs/tables_4_1_4_2
