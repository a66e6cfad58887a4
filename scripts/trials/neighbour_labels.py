"""Issue 33 probe: do smarl-improve's labels depend on more than the role's observation?

For every decision of the last DAgger round, the nearest decision of the earlier rounds in the
standardised observation: the regret of taking that neighbour's pick (label gain of the own
pick minus that of the neighbour's), by distance. If near-identical observations still disagree
on the pick, the labels depend on state the observation does not hold.

    python scripts/trials/neighbour_labels.py /work/hw/easy_maddpg_s0/probe_labels2 1
"""

import csv
import sys

import torch

from smarl.improve import ImproveConfig, pick


def main(folder, step):
    rows = csv.DictReader(open(f"{folder}/rounds.csv"))
    counts = [int(r["labels"]) for r in rows if r["step"] == step]
    data, margin = torch.load(f"{folder}/labels_{step}.pt"), ImproveConfig().margin
    split = counts[-2]
    for k, name in enumerate(("leader", "follower")):
        obs, gains = data["obs"][k], data["gains"][k]
        std = obs[:split].std(0)
        keep = std > 1e-6
        z = (obs[:, keep] - obs[:split, keep].mean(0)) / std[keep]
        distance, nearest = torch.cdist(z[split:], z[:split]).min(dim=1)
        col = lambda d, c=gains.shape[1]: (d % c)[:, None]  # noqa: E731
        val = gains[split:]
        own, theirs = pick(val, margin), pick(gains[:split][nearest], margin)
        regret = (val.gather(1, col(own)) - val.gather(1, col(theirs))).squeeze(1)
        crash = (val.gather(1, col(theirs)).squeeze(1) < -100) & (val.max(1).values > -100)
        base = (val.gather(1, col(own))).squeeze(1)  # the base's gain is 0
        print(f"{name}: held-out {len(val)}, base regret {base.mean():.2f}")
        edges = torch.quantile(distance, torch.tensor([0.0, 0.1, 0.25, 0.5, 0.75, 1.0]))
        for lo, hi in zip(edges[:-1], edges[1:], strict=True):
            sel = (distance >= lo) & (distance <= hi)
            print(
                f"  distance {lo:.2f}-{hi:.2f}: neighbour's pick regret {regret[sel].mean():.2f},"
                f" crash-miss {crash[sel].float().mean():.3f}, same pick "
                f"{(own[sel] == theirs[sel]).float().mean():.2f} ({int(sel.sum())})"
            )


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2])
