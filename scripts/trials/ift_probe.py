"""Why an implicit (IFT) run's samples fall back (issue 35): at a checkpoint, over the newest
2048 replay rows, the fraction whose followers' own-action Hessian is negative definite, the
fraction valid under several Newton-step bounds, the Newton step to the critics' argmax and
how many follower action components sit near the action bound.

    python scripts/trials/ift_probe.py <run folder or checkpoint .pt>
"""

import sys

import torch

from smarl.diagnose import newest_rows
from smarl.implicit import implicit_slopes, negative_definite, stationarity_rows

algo, batch, state = newest_rows(sys.argv[1], 2048)
live, _ = algo.live_actions(batch)
context = algo.update_context(batch, live)
leader = 0
responses = algo.response_cascade(batch, leader, live[leader], context[leader])
at = algo.with_action(context[leader], {leader: live[leader], **responses})
joint = torch.cat([a.detach() for a in at], dim=1)


def q(a: torch.Tensor) -> torch.Tensor:
    return algo.critic_values(algo.critic, batch.obs, a.expand(algo.n, -1, -1))


levels = [lv for lv in algo.hierarchy.by_level if lv[0] in algo.hierarchy.followers[leader]]
print("levels", levels, "joint", joint.shape, "env steps", state["loop"]["env_steps"])
for bound in (None, 0.1, 0.3, 1.0):
    _, ok = implicit_slopes(q, joint, algo.action_slices, leader, levels, bound)
    print(f"max_newton_step={bound}: valid {ok.float().mean():.3f}")
own = {j: algo.action_slices[j] for j in levels[0]}
r, grad = stationarity_rows(q, joint, own)
cols = torch.cat([torch.arange(s.start, s.stop) for s in own.values()])
h = r[:, :, cols]
nd = negative_definite(h)
eig = torch.linalg.eigvalsh(0.5 * (h + h.transpose(1, 2)))
print(
    "neg. definite",
    nd.float().mean().item(),
    "largest eigenvalue quantiles",
    torch.quantile(eig[:, -1], torch.tensor([0.1, 0.5, 0.9])).tolist(),
)
safe = torch.where(nd[:, None, None], h, -torch.eye(len(cols)).expand_as(h))
newton = torch.linalg.solve(safe, grad[..., None]).squeeze(-1).abs().amax(1)
print(
    "Newton step (ND samples) quantiles 10/50/90%",
    torch.quantile(newton[nd], torch.tensor([0.1, 0.5, 0.9])).tolist() if nd.any() else None,
)
print(
    "|dQ/da_F| median",
    grad.abs().median().item(),
    "followers' |a| > 0.95:",
    (joint[:, cols].abs() > 0.95).float().mean().item(),
)
