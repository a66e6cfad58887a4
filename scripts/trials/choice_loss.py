"""Issue 33 probe: does fitting what is scored (the pick's regret) beat regressing every gain?

smarl-improve's learner regresses all C gains by MSE and picks the best; only the pick counts.
Held-out fits as in target_transform.py (trained on every DAgger round but the last, scored on
the last round's states), entity heads, one loss each:

- mse: the gains clipped to +-250, MSE (smarl-improve's fit);
- regret: the expected regret of a softmax over the outputs, sum_c pi_c (max_g - g_c) / 50
  (cost-sensitive classification, as AggreVaTe's reduction states it);
- soft T: cross-entropy to softmax(g / T) (soft labels of the gains);
- mse + regret: both, summed.

The base's gain is 0 plus the margin, so that every loss keeps smarl-improve's preference for
the base. A classifier picks its argmax.

    python scripts/trials/choice_loss.py /work/hw/easy_maddpg_s0/entities_h16 2
"""

import sys
import time

import torch
from target_transform import CRASH, load_step

from smarl.improve import choice_head

torch.set_num_threads(1)
ENTITIES = (6, 4, 4)  # highway_easy: own features, then 4 seen vehicles of 4 features


def with_margin(gains, margin):
    g = gains.clone()
    g[:, -1] = margin
    return g


def loss_fn(name):
    def mse(out, g):
        return (out - g.clamp(-250, 250)).pow(2).mean()

    def regret(out, g):
        pi = out.softmax(1)
        return (pi * (g.max(1, keepdim=True).values - g)).sum(1).mean() / 50

    def soft(temp):
        return lambda out, g: -(torch.softmax(g / temp, 1) * out.log_softmax(1)).sum(1).mean()

    table = {
        "mse": mse,
        "regret": regret,
        "soft 2": soft(2.0),
        "soft 10": soft(10.0),
        "mse + regret": lambda out, g: mse(out, g) / 100 + regret(out, g),
    }
    return table[name]


def fit(obs, gains, loss, seed, steps=6000, batch=512, lr=1e-3):
    g = torch.Generator().manual_seed(seed)
    torch.manual_seed(seed)
    head = choice_head(obs.shape[1], gains.shape[1], [256, 256], ENTITIES)
    opt = torch.optim.Adam(head.parameters(), lr=lr)
    for _ in range(steps):
        idx = torch.randint(len(obs), (batch,), generator=g)
        value = loss(head(obs[idx]), gains[idx])
        opt.zero_grad()
        value.backward()
        opt.step()
    return head


def score(mine, gains):
    """Regret of the picks ``mine`` (column indices) against the label's pick, the crash-miss
    rate and how often a pick overrides the base."""
    chosen = gains.gather(1, mine[:, None]).squeeze(1)
    regret = gains.max(1).values - chosen
    safe = gains.max(1).values > CRASH
    miss = ((chosen < CRASH) & safe).float().mean()
    return float(regret.mean()), float(miss), float((mine != gains.shape[1] - 1).float().mean())


def main(folder, step, names):
    data, counts, margin = load_step(folder, step)
    train, val = torch.arange(counts[-2]), torch.arange(counts[-2], counts[-1])
    print(f"labels per round {counts}; train {len(train)}, validate {len(val)}")
    for k, role in enumerate(("leader", "follower")):
        obs, gains = data["obs"][k], with_margin(data["gains"][k], margin)
        base = torch.full((len(val),), gains.shape[1] - 1)
        r, m, _ = score(base, gains[val])
        print(f"{role}: base regret {r:.2f}, crash-miss {m:.3f}")
        for name in names:
            t = time.time()
            head = fit(obs[train], gains[train], loss_fn(name), seed=0)
            with torch.no_grad():
                r, m, o = score(head(obs[val]).argmax(1), gains[val])
            print(
                f"  {name}: held-out regret {r:.2f}, crash-miss {m:.3f}, overrides {o:.2f} "
                f"({time.time() - t:.0f} s)",
                flush=True,
            )


if __name__ == "__main__":
    default = ["mse", "regret", "soft 2", "soft 10", "mse + regret"]
    main(sys.argv[1], sys.argv[2], sys.argv[3].split(",") if len(sys.argv) > 3 else default)
