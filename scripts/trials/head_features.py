"""Issue 33 probe: does a head input that resolves sharp boundaries fit the labels better?

Held-out fits as in target_transform.py (clip 250), the head's input being the observation,
or the observation with per seen vehicle times to contact (dx over the closing speed, ahead
and behind) and lateral gaps, or with random Fourier features (Tancik et al. 2020).

    python scripts/trials/head_features.py /work/hw/easy_maddpg_s0/probe_labels2 1
"""

import sys

import torch
from target_transform import fit, load_step, scores

OWN, SEEN, PER = 6, 4, 4  # highway_easy's layout: own features, seen vehicles, 4 features each


def contact_features(obs):
    seen = obs[:, OWN : OWN + SEEN * PER].view(len(obs), SEEN, PER)
    dx, dy, dvx = seen[..., 0], seen[..., 1], seen[..., 2]
    ahead = (dx / (-dvx).clamp(min=1e-2)).where((dx > 0) & (dvx < 0), torch.full_like(dx, 10.0))
    behind = (-dx / dvx.clamp(min=1e-2)).where((dx < 0) & (dvx > 0), torch.full_like(dx, 10.0))
    return torch.cat([obs, ahead.clamp(max=10.0), behind.clamp(max=10.0), dy.abs()], dim=1)


def fourier(scale, n=128, seed=0):
    proj = {}

    def features(obs):
        if "B" not in proj:
            g = torch.Generator().manual_seed(seed)
            proj["B"] = torch.randn(obs.shape[1], n, generator=g) * scale
        z = obs @ proj["B"]
        return torch.cat([obs, z.sin(), z.cos()], dim=1)

    return features


def main(folder, step):
    data, counts, margin = load_step(folder, step)
    train, val = torch.arange(counts[-2]), torch.arange(counts[-2], counts[-1])
    inputs = {
        "observation": lambda o: o,
        "+ times to contact": contact_features,
        "+ Fourier 1": fourier(1.0),
        "+ Fourier 3": fourier(3.0),
    }
    for k, name in enumerate(("leader", "follower")):
        obs, gains = data["obs"][k], data["gains"][k]
        print(name)
        for label, features in inputs.items():
            x = features(obs)
            head = fit(x[train], gains[train].clamp(-250, 250), seed=0)
            with torch.no_grad():
                r, m, o = scores(head(x[val]), gains[val], margin)
            print(f"  {label}: held-out regret {r:.2f}, crash-miss {m:.3f}", flush=True)


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2])
