"""Issue 33 probe: continue a finished two-step smarl-improve run's step 2 with more DAgger rounds.

Copies <run>/<src>'s state to <run>/<src>_r<rounds> as if its step 2 had stopped after its own
rounds of <rounds> (its labels and heads kept), so that

    smarl-improve <run> steps=2 rounds=<rounds> <the run's keys> out=<src>_r<rounds>

runs only the rounds after the source's (step 1 stays the source's: its learners and labels).

    python scripts/trials/extend_rounds.py /work/hw/easy_maddpg_s0 entities_h16 12
"""

import os
import shutil
import sys

import torch

run, src_name, rounds = sys.argv[1], sys.argv[2], int(sys.argv[3])
src, dst_name = f"{run}/{src_name}", f"{src_name}_r{rounds}"
dst = f"{run}/{dst_name}"
os.makedirs(dst, exist_ok=True)
progress = torch.load(f"{src}/progress.pt", weights_only=False)
assert len(progress["done_steps"]) == 2, "expects a finished two-step run"
done_rounds = progress["config"]["rounds"]
assert rounds > done_rounds, f"the source ran {done_rounds} rounds already"
step2 = progress["done_steps"].pop()
progress["config"].update(rounds=rounds, out=dst_name)
progress.update(step=1, round=done_rounds, data=torch.load(f"{src}/labels_2.pt"), heads=step2)
torch.save(progress, f"{dst}/progress.pt")
for name in ("rounds.csv", "step_1.pt", "labels_1.pt"):
    shutil.copy(f"{src}/{name}", dst)
print(f"continue with rounds={rounds} out={dst_name} from round {done_rounds}")
