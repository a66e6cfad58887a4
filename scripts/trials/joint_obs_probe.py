import sys

import torch

sys.path.insert(0, "scripts/trials")
from heldout_fit import fit, regret

torch.set_num_threads(1)
p = torch.load(sys.argv[1] + "/progress.pt", weights_only=False)
obs, gains = p["data"]["obs"], p["data"]["gains"]
n = len(gains[0])
perm = torch.randperm(n, generator=torch.Generator().manual_seed(0))
val = perm[: n // 5]
joint = torch.cat(obs, 1)
for k, name in enumerate(("leader", "follower")):
    for frac in (0.2, 0.4, 0.8):
        train = perm[n // 5 : n // 5 + int(frac * n)]
        for label, x in (("own", obs[k]), ("joint", joint)):
            head = fit(x[train], gains[k][train], [256, 256], 3000, False)
            print(
                f"{name} train {len(train)} {label}: train {regret(head, x[train], gains[k][train], 0.5):.2f} held-out {regret(head, x[val], gains[k][val], 0.5):.2f}",
                flush=True,
            )
