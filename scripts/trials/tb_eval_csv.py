"""A run's evaluation curve from its TensorBoard events, as CSV on stdout (issue 33 item 5's
`results/highway/thesis_row/<algo>_s0_eval.csv`):

    python scripts/trials/tb_eval_csv.py /work/thesis-runs/highway_row/smarl_s0 > smarl_s0_eval.csv

Columns: env_step, leader, follower_1, crash_rate, mean_forward_speed (the highway's eval tags).
"""

import sys

from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

TAGS = [
    "eval/return/leader",
    "eval/return/follower_1",
    "eval/crash_rate",
    "eval/mean_forward_speed",
]

events = EventAccumulator(sys.argv[1] + "/tb", size_guidance={"scalars": 0})
events.Reload()
series = {tag: {e.step: e.value for e in events.Scalars(tag)} for tag in TAGS}
print("env_step,leader,follower_1,crash_rate,mean_forward_speed")
for step in sorted(series[TAGS[0]]):
    print(",".join([str(step)] + [f"{series[tag][step]:.4f}" for tag in TAGS]))
