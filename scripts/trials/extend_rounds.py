"""Issue 33 probe: continue a finished two-step smarl-improve run's step 2 with more DAgger rounds.

Copies <run>/<src>'s state to <run>/<src>_r<rounds> as if its step 2 had stopped after its own
rounds of <rounds> (its labels and heads kept), so that

    smarl-improve <run> steps=2 rounds=<rounds> <the run's keys> out=<src>_r<rounds>

runs only the rounds after the source's (step 1 stays the source's: its learners and labels).

    python scripts/trials/extend_rounds.py /work/hw/easy_maddpg_s0 entities_h16 12

Keys after the rounds change the config of the rounds to come, e.g. `select=best` (the best
of the new rounds' fits is kept: the source's fits before them were not saved).
"""

import os
import shutil
import sys
from dataclasses import asdict

import torch

from smarl.improve import parse_args

run, src_name, rounds, keys = sys.argv[1], sys.argv[2], int(sys.argv[3]), sys.argv[4:]
suffix = "".join(f"_{k.replace('=', '')}" for k in keys)
src, dst_name = f"{run}/{src_name}", f"{src_name}_r{rounds}{suffix}"
dst = f"{run}/{dst_name}"
os.makedirs(dst, exist_ok=True)
progress = torch.load(f"{src}/progress.pt", weights_only=False)
assert len(progress["done_steps"]) == 2, "expects a finished two-step run"
done_rounds = progress["config"]["rounds"]
assert rounds > done_rounds, f"the source ran {done_rounds} rounds already"
step2 = progress["done_steps"].pop()
stored = [f"{k}={v}" for k, v in progress["config"].items() if k not in ("rounds", "out")]
_, cfg = parse_args([run, *stored, *keys, f"rounds={rounds}", f"out={dst_name}"])
progress["config"] = asdict(cfg)
progress.update(step=1, round=done_rounds, data=torch.load(f"{src}/labels_2.pt"), heads=step2)
torch.save(progress, f"{dst}/progress.pt")
for name in ("rounds.csv", "step_1.pt", "labels_1.pt"):
    shutil.copy(f"{src}/{name}", dst)
print(f"continue with rounds={rounds} out={dst_name} from round {done_rounds}")
