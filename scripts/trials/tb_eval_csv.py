"""A run's evaluation curve from its TensorBoard events, as CSV on stdout (issue 33 item 5's
`results/highway/thesis_row/<algo>_s0_eval.csv`, issue 35's predator_prey runs):

    python scripts/trials/tb_eval_csv.py /work/thesis-runs/highway_row/smarl_s0 > smarl_s0_eval.csv

Columns: env_step, the return of every role (``eval/return/<role>``), then the env's other
evaluation scalars (the highway's crash_rate, mean_forward_speed; the particle envs'
collisions_per_episode), each named by its last path part.
"""

import sys

from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

events = EventAccumulator(sys.argv[1] + "/tb", size_guidance={"scalars": 0})
events.Reload()
tags = [t for t in events.Tags()["scalars"] if t.startswith("eval/")]
returns = [t for t in tags if t.startswith("eval/return/")]
tags = returns + [t for t in tags if t not in returns and t.count("/") == 1]
series = {tag: {e.step: e.value for e in events.Scalars(tag)} for tag in tags}
print(",".join(["env_step"] + [tag.split("/")[-1] for tag in tags]))
for step in sorted(series[tags[0]]):
    print(",".join([str(step)] + [f"{series[tag].get(step, float('nan')):.4f}" for tag in tags]))
