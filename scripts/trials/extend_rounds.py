"""Issue 33 probe: continue a finished smarl-improve step with more DAgger rounds.

Copies <run>/entities_h16's state to <run>/entities_h16_r12 as if its step 2 had stopped after
round 6 of 12 (its labels and heads kept), so that `smarl-improve <run> steps=2 rounds=12
head=entities horizon=16 gain_clip=250 out=entities_h16_r12` runs rounds 7-12 only.

    python scripts/trials/extend_rounds.py   (paths below: MADDPG s0 on highway_easy)
"""

import os
import shutil

import torch

src = "/work/hw/easy_maddpg_s0/entities_h16"
dst = "/work/hw/easy_maddpg_s0/entities_h16_r12"
os.makedirs(dst, exist_ok=True)
progress = torch.load(f"{src}/progress.pt", weights_only=False)
assert len(progress["done_steps"]) == 2, "expects a finished two-step run"
step2 = progress["done_steps"].pop()
progress["config"].update(rounds=12, out="entities_h16_r12")
progress.update(step=1, round=6, data=torch.load(f"{src}/labels_2.pt"), heads=step2)
torch.save(progress, f"{dst}/progress.pt")
for name in ("rounds.csv", "step_1.pt", "labels_1.pt"):
    shutil.copy(f"{src}/{name}", dst)
print("continue with rounds=12 out=entities_h16_r12 from round", progress["round"])
