import sys

import torch

sys.path.insert(0, "scripts/trials")
from heldout_fit import regret

from smarl.improve import choice_head

torch.set_num_threads(1)
p = torch.load(sys.argv[1] + "/progress.pt", weights_only=False)
obs, gains = p["data"]["obs"], p["data"]["gains"]
n = len(gains[0])
perm = torch.randperm(n, generator=torch.Generator().manual_seed(0))
val, train = perm[: n // 5], perm[n // 5 :]
for hidden in ([256, 256], [512, 512], [256, 256, 256]):
    for k, name in enumerate(("leader", "follower")):
        torch.manual_seed(0)
        g = torch.Generator().manual_seed(0)
        head = choice_head(24, 10, hidden)
        opt = torch.optim.Adam(head.parameters(), lr=1e-3)
        x, y = obs[k][train], gains[k][train].clamp(-50, 50)
        curve = []
        for s in range(1, 6001):
            idx = torch.randint(len(x), (512,), generator=g)
            loss = (head(x[idx]) - y[idx]).pow(2).mean()
            opt.zero_grad()
            loss.backward()
            opt.step()
            if s % 500 == 0:
                curve.append(f"{regret(head, obs[k][val], gains[k][val], 0.5):.1f}")
        print(name, hidden, "held-out regret every 500 steps:", " ".join(curve), flush=True)
