"""Issue 33 probe: rerun a finished smarl-improve run's last step with other settings.

Copies <run>/<src> to <run>/<dst> with its last step undone (its learners, labels and rows
dropped; the steps before it kept) and the config's keys changed, so that

    smarl-improve <run> <the run's keys, changed> out=<dst>

runs the last step again (e.g. `copies=512`: 4x the labels per DAgger round).

    python scripts/trials/redo_step.py /work/hw/easy_maddpg_s0 entities_h16 entities_h16_c512 \
        copies=512
"""

import os
import shutil
import sys
from dataclasses import asdict

import torch

from smarl.improve import parse_args

run, src_name, dst_name, keys = sys.argv[1], sys.argv[2], sys.argv[3], sys.argv[4:]
src, dst = f"{run}/{src_name}", f"{run}/{dst_name}"
os.makedirs(dst, exist_ok=True)
progress = torch.load(f"{src}/progress.pt", weights_only=False)
steps = len(progress["done_steps"])
assert progress["step"] == steps and progress["round"] == -1, "expects a finished run"
progress["done_steps"].pop()
progress["rows"] = [row for row in progress["rows"] if int(row["step"]) < steps]
changed = {k: v for k, v in progress["config"].items() if k != "out"}
_, cfg = parse_args([run, *[f"{k}={v}" for k, v in changed.items()], *keys, f"out={dst_name}"])
progress["config"] = asdict(cfg)
progress.update(step=steps - 1, round=-1, data=None, heads=None)
torch.save(progress, f"{dst}/progress.pt")
for s in range(1, steps):
    for kind in ("step", "labels"):
        shutil.copy(f"{src}/{kind}_{s}.pt", dst)
print(f"rerun step {steps} with out={dst_name} {' '.join(keys)}")
