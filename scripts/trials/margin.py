import sys
import torch
sys.path.insert(0, "scripts/trials")  # heldout_fit.py from 55bea5f
from heldout_fit import fit
from smarl.improve import pick
torch.set_num_threads(1)
p = torch.load(sys.argv[1] + "/progress.pt", weights_only=False)
obs, gains = p["data"]["obs"], p["data"]["gains"]
n = len(gains[0])
perm = torch.randperm(n, generator=torch.Generator().manual_seed(0))
val, train = perm[: n // 5], perm[n // 5 :]
for k in range(len(obs)):
    head = fit(obs[k][train], gains[k][train], [256, 256], 3000, False)
    g = gains[k][val]
    with torch.no_grad():
        pred = head(obs[k][val])
    best = g.gather(1, pick(g, 0.5)[:, None] % g.shape[1])[:, 0]
    out = []
    for m in (0.5, 2, 5, 10, 20):
        mine = pick(pred, m) % g.shape[1]
        got = g.gather(1, mine[:, None])[:, 0]
        out.append(f"m={m}: regret {float((best - got).mean()):.2f}, deviates {float((mine != g.shape[1] - 1).float().mean()):.2f}, picks losing >20: {float((got < -20).float().mean()):.3f}")
    print(f"role {k}:", " | ".join(out), flush=True)
