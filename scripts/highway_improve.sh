#!/usr/bin/env bash
# Issue 33's ladder with smarl-improve (docs/highway.md): for each case and seed, train the
# 200k base run at the highway preset if it is not there, improve it with the highway recipe
# (`recipe=rollout`: conf/improve/rollout.yaml, what `smarl-run ... improve=rollout` runs;
# two policy-iteration steps, 6 DAgger rounds of 128 copies with one head per role, then 12
# of 512 copies with the mean of 3 heads, each step keeping its best-validated fit: the
# strongest settings measured, docs/highway.md; resumes from its progress.pt), and copy the
# small results (rounds.csv, summary.json) to results/highway/improve/<case>_s<seed>_recipe/.
#
#   bash scripts/highway_improve.sh RUNS_DIR CASE SEED [CASE SEED ...] [-- KEY=VALUE ...]
#   bash scripts/highway_improve.sh /work/hw easy_maddpg 0 easy_smarl 0
#   bash scripts/highway_improve.sh /work/hw easy_maddpg 0 -- ensemble=1 out=recipe_one_head
#
# Keys after `--` go to smarl-improve (ImproveConfig) and win over the recipe's. With
# `out=NAME` the results are read from <run>/NAME and copied to
# results/highway/improve/<case>_s<seed>_NAME/.
#
# Cases: rung1 (one car, three obstacles, MADDPG), two_lane (one car, two lanes, an obstacle
# in each, MADDPG), pair_two_lane (two cars, two lanes, an obstacle in each, MADDPG),
# pair_free_lane (two cars, three lanes, two obstacles: a lane always free, MADDPG),
# easy_maddpg / easy_smarl (highway_easy, two cars, SMARL linear), hard_maddpg / hard_smarl
# (highway_hard). Every run is deterministic: a new machine retrains the same base runs in
# about 4 minutes each and resumes nothing it lacks.
set -euo pipefail
cd "$(dirname "$0")/.."
runs=$1
mkdir -p "$runs"
shift
py=.venv/bin/python
cases=()
while [ $# -gt 0 ] && [ "$1" != -- ]; do cases+=("$1"); shift; done
[ $# -gt 0 ] && shift  # the --
improve_keys=("$@")
recipe=(recipe=rollout out=recipe)
out_name=recipe
for key in "${improve_keys[@]}"; do
  case $key in out=*) out_name=${key#out=} ;; esac
done
suffix=_$out_name
set -- "${cases[@]}"
while [ $# -ge 2 ]; do
  name=$1 seed=$2
  shift 2
  case $name in
    rung1) args=(algo=maddpg env=highway_easy env.n_agents=1) ;;
    two_lane) args=(algo=maddpg env=highway_easy env.n_agents=1 env.n_lanes=2 env.n_obstacles=2
                    env.n_observed_obstacles=2) ;;
    pair_two_lane) args=(algo=maddpg env=highway_easy env.n_lanes=2 env.n_obstacles=2
                         env.n_observed_obstacles=2 'env.author.start_lane=[0,1]') ;;
    pair_free_lane) args=(algo=maddpg env=highway_easy env.n_obstacles=2) ;;
    easy_maddpg) args=(algo=maddpg env=highway_easy) ;;
    easy_smarl) args=(algo=smarl env=highway_easy schedule=linear) ;;
    hard_maddpg) args=(algo=maddpg env=highway_hard) ;;
    hard_smarl) args=(algo=smarl env=highway_hard schedule=linear) ;;
    *) echo "unknown case $name (rung1 two_lane pair_two_lane pair_free_lane easy_maddpg easy_smarl" \
            "hard_maddpg hard_smarl)" >&2
       exit 2 ;;
  esac
  dir=$runs/${name}_s$seed
  if [ ! -f "$dir/summary.json" ]; then
    .venv/bin/smarl-run "${args[@]}" seed="$seed" progress=false hydra.run.dir="$dir" \
      > "$dir.train.log" 2>&1
  fi
  OMP_NUM_THREADS=1 .venv/bin/smarl-improve "$dir" "${recipe[@]}" "${improve_keys[@]}" \
    >> "$dir.$out_name.log" 2>&1
  out=results/highway/improve/${name}_s$seed$suffix
  mkdir -p "$out"
  cp "$dir/$out_name/rounds.csv" "$dir/$out_name/summary.json" "$out/"
  "$py" -c "import json; d = json.load(open('$dir/summary.json')); print(json.dumps(
    {'base_run': {'eval': d['eval'], 'env_steps': d['env_steps'], 'seed': d['seed']},
     'command': 'smarl-run ${args[*]} seed=$seed; smarl-improve <run> ${recipe[*]} ${improve_keys[*]}'},
    indent=2))" > "$out/base_run.json"
done
