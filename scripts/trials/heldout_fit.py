"""Issue 33 probe: do smarl-improve's learners underfit or overfit the two-car labels?

Reads a run's improve progress.pt (its DAgger data so far), fits each role's learner on the
labels of all rounds but the last and scores the regret on the last round's labels (states
the previous learner drove into, never trained on), for several learner settings.

    python scripts/trials/heldout_fit.py /work/hw/easy_maddpg_s0/improve_512
"""

import sys
import time

import torch

from smarl.improve import ImproveConfig, choice_head, pick

torch.set_num_threads(1)


def regret(head, obs, gains, margin):
    with torch.no_grad():
        labels, mine = pick(gains, margin), pick(head(obs), margin)
        col = lambda d: (d % gains.shape[1])[:, None]  # noqa: E731
        return float((gains.gather(1, col(labels)) - gains.gather(1, col(mine))).mean())


def fit(obs, gains, hidden, steps, standardize, seed=0, lr=1e-3, clip=50.0, batch=512, wd=0.0):
    g = torch.Generator().manual_seed(seed)
    torch.manual_seed(seed)
    mean, std = obs.mean(0), obs.std(0).clamp(min=1e-6)
    head = choice_head(obs.shape[1], gains.shape[1], hidden)
    norm = (lambda o: (o - mean) / std) if standardize else (lambda o: o)
    opt = torch.optim.AdamW(head.parameters(), lr=lr, weight_decay=wd)
    target = gains.clamp(-clip, clip)
    for _ in range(steps):
        idx = torch.randint(len(obs), (batch,), generator=g)
        loss = (head(norm(obs[idx])) - target[idx]).pow(2).mean()
        opt.zero_grad()
        loss.backward()
        opt.step()
    return lambda o: head(norm(o))


def main(folder):
    progress = torch.load(f"{folder}/progress.pt", weights_only=False)
    counts = [int(r["labels"]) for r in progress["rows"] if r["step"] == progress["step"] + 1]
    data = progress["data"]
    margin = ImproveConfig().margin
    n = counts[-1]
    if len(counts) > 1:  # the last round's labels: states the previous learner drove into
        train, val = torch.arange(counts[-2]), torch.arange(counts[-2], n)
    else:  # one round: a random fifth
        perm = torch.randperm(n, generator=torch.Generator().manual_seed(0))
        train, val = perm[n // 5 :], perm[: n // 5]
    print(f"labels per round {counts}; train {len(train)}, validate {len(val)}")
    settings = [  # hidden, steps, standardize, gain clip, weight decay
        ([256, 256], 500, False, 50.0, 0.0),
        ([256, 256], 1500, False, 50.0, 0.0),
        ([256, 256], 3000, False, 50.0, 0.0),
        ([256, 256], 6000, False, 50.0, 0.0),
        ([256, 256], 1500, True, 50.0, 0.0),
        ([64, 64], 3000, False, 50.0, 0.0),
        ([256, 256], 6000, False, 50.0, 1.0),
    ]
    for k, name in enumerate(("leader", "follower")):
        obs, gains = data["obs"][k], data["gains"][k]
        base = lambda o, c=gains.shape[1]: torch.zeros(len(o), c)  # noqa: E731
        mean = gains[train].mean(0)
        const = lambda o, m=mean: m.expand(len(o), -1)  # noqa: E731
        for label, head in (("always the base", base), ("the mean gains", const)):
            print(f"  {name} {label}: held-out {regret(head, obs[val], gains[val], margin):.2f}")
        for hidden, steps, standardize, clip, wd in settings:
            t = time.time()
            head = fit(obs[train], gains[train], hidden, steps, standardize, clip=clip, wd=wd)
            print(
                f"  {name} {hidden} {steps} std={standardize} clip={clip} wd={wd}: train regret "
                f"{regret(head, obs[train], gains[train], margin):.2f}, held-out "
                f"{regret(head, obs[val], gains[val], margin):.2f} ({time.time() - t:.0f} s)",
                flush=True,
            )


if __name__ == "__main__":
    main(sys.argv[1])
