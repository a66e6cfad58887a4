"""Issue 33 probe: one more policy-iteration step over a finished smarl-improve run.

Copies <run>/<src> (finished, S steps) to <run>/<dst> as a run of S + 1 steps whose first S
are done, with `rounds` DAgger rounds for the new step (the config's `rounds` then names the
new step's only; the earlier steps keep what they ran, their rows in rounds.csv), so that

    smarl-improve <run> steps=S+1 rounds=<rounds> <the run's other keys> out=<dst>

runs the new step only.

    python scripts/trials/add_step.py /work/hw/easy_maddpg_s0 entities_h16_r12 \
        entities_h16_r12_step3 6
"""

import os
import shutil
import sys

import torch

run, src_name, dst_name, rounds = sys.argv[1], sys.argv[2], sys.argv[3], int(sys.argv[4])
src, dst = f"{run}/{src_name}", f"{run}/{dst_name}"
os.makedirs(dst, exist_ok=True)
progress = torch.load(f"{src}/progress.pt", weights_only=False)
steps = len(progress["done_steps"])
assert progress["step"] == steps and progress["round"] == -1, "expects a finished run"
progress["config"].update(steps=steps + 1, rounds=rounds, out=dst_name)
torch.save(progress, f"{dst}/progress.pt")
for name in ["rounds.csv"] + [
    f"{kind}_{s}.pt" for s in range(1, steps + 1) for kind in ("step", "labels")
]:
    shutil.copy(f"{src}/{name}", dst)
print(f"continue with steps={steps + 1} rounds={rounds} out={dst_name}")
