#!/usr/bin/env bash
# run queued highway diagnostics one after another: each line of queue.txt = name + overrides
cd /work/exp; export PYTHONPATH=/work/exp/src
while true; do
  line=$(head -n1 queue.txt 2>/dev/null)
  [ -z "$line" ] && { sleep 20; continue; }
  sed -i 1d queue.txt
  name=${line%% *}; args=${line#* }
  [ -d runs/$name ] && continue
  echo "$(date +%T) start $name: $args" >> queue.log
  nice -n 5 /work/main/.venv/bin/smarl-run $args checkpoint_interval=50000 keep_checkpoints=10 progress=false hydra.run.dir=/work/exp/runs/$name > runs_$name.log 2>&1
  echo "$(date +%T) done $name: $(tail -3 runs_$name.log | head -1)" >> queue.log
done
