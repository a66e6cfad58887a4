"""Issue 33 probe: does a head that shares one encoder across the seen vehicles fit better?

Held-out fits as in target_transform.py (clip 250) of a head whose four seen vehicles (the
other car and the nearest obstacle of each lane, 4 features each) pass one shared 2 x 64
encoder before a 2 x 256 MLP over [own features, the four codes, the rest], against the
plain 2 x 256 head.

    python scripts/trials/lane_shared.py /work/hw/easy_maddpg_s0/probe_labels2 1
"""

import sys

import torch
from head_features import OWN, PER, SEEN
from target_transform import fit, load_step, scores
from torch import nn

from smarl.improve import choice_head


class SharedSeen(nn.Module):
    def __init__(self, obs_dim, n_choices, code=32):
        super().__init__()
        self.encoder = nn.Sequential(nn.Linear(PER, 64), nn.ReLU(), nn.Linear(64, code), nn.ReLU())
        self.head = choice_head(obs_dim - SEEN * PER + SEEN * code, n_choices, [256, 256])

    def forward(self, obs):
        seen = obs[:, OWN : OWN + SEEN * PER].view(len(obs), SEEN, PER)
        codes = self.encoder(seen).flatten(1)
        return self.head(torch.cat([obs[:, :OWN], codes, obs[:, OWN + SEEN * PER :]], dim=1))


def main(folder, step):
    data, counts, margin = load_step(folder, step)
    train, val = torch.arange(counts[-2]), torch.arange(counts[-2], counts[-1])
    for k, name in enumerate(("leader", "follower")):
        obs, gains = data["obs"][k], data["gains"][k]
        target, d, c = gains[train].clamp(-250, 250), obs.shape[1], gains.shape[1]
        for label, make in (
            ("2 x 256", lambda d=d, c=c: choice_head(d, c, [256, 256])),
            ("shared encoder", lambda d=d, c=c: SharedSeen(d, c)),
        ):
            torch.manual_seed(0)
            head = fit(obs[train], target, 0, head=make())
            with torch.no_grad():
                r, m, _ = scores(head(obs[val]), gains[val], margin)
            print(f"{name} {label}: held-out regret {r:.2f}, crash-miss {m:.3f}", flush=True)


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2])
