"""Issue 33 probe: the step-2 learner's picks are optimistic (the max of noisy predictions).

On held-out states (the last DAgger round's) the step-2 leader's head, where it overrides the
base, predicts a gain of 9.5 on average for a true 0.6 (`decompose_regret.py`). Two remedies,
scored by held-out regret per decision (fits as smarl-improve's: entity heads, clip 250,
6000 Adam steps; mean of `seeds` fits):

- margin: one head on every training label, picking where its best predicted gain beats the
  base by the margin (smarl-improve's default 0.5);
- cross: two heads fitted on the two halves of the training labels; head A picks its best
  choice, head B's gain for that choice decides whether it replaces the base, and the other way
  round, averaged (double estimation as in double Q-learning: the pick's noise does not
  inflate its own estimate);
- mean2: the two halves' heads averaged, then the usual pick.

    python scripts/trials/pick_bias.py /work/hw/easy_maddpg_s0/entities_h16 2 [seeds]
"""

import sys
import time
from pathlib import Path

import torch
from reference_targets import fit
from target_transform import load_step

from smarl.improve import BASE, choice_head, load_run, pick

torch.set_num_threads(1)
MARGINS = (0.5, 2.0, 5.0, 10.0, 20.0)


def regret(gains, decisions):
    col = lambda d: (d % gains.shape[1])[:, None]  # noqa: E731 (BASE -> the last column)
    best = gains.gather(1, col(pick(gains, 0.5)))
    return float((best - gains.gather(1, col(decisions))).mean())


def cross_pick(a, b, margin):
    choice = a[:, :-1].argmax(1)
    keep = b.gather(1, choice[:, None])[:, 0] > margin
    return torch.where(keep, choice, torch.full_like(choice, BASE))


def fitted(obs, gains, block, seed):
    torch.manual_seed(seed)
    head = choice_head(obs.shape[1], gains.shape[1], [256, 256], block)
    return fit(head, obs, gains.clamp(-250, 250), torch.ones_like(gains), seed=seed)


def main(folder, step, seeds):
    data, counts, _ = load_step(folder, step)
    block = load_run(Path(folder).parent, 1)[1].spec.entity_block
    n, n_train = counts[-1], counts[-2]
    train, val = torch.arange(n_train), torch.arange(n_train, n)
    for k, role in enumerate(["leader", "follower"][: len(data["obs"])]):
        obs, gains = data["obs"][k], data["gains"][k]
        g = gains[val]
        print(f"{role}, step {step}: base held-out {regret(g, torch.full((len(g),), BASE)):.2f}")
        rows: dict[str, float] = {}
        t = time.time()
        for seed in range(seeds):
            heads = [fitted(obs[train], gains[train], block, seed)]
            halves = torch.randperm(n_train, generator=torch.Generator().manual_seed(seed))
            halves = (train[halves[: n_train // 2]], train[halves[n_train // 2 :]])
            heads += [fitted(obs[h], gains[h], block, seed) for h in halves]
            with torch.no_grad():
                full, a, b = (head(obs[val]) for head in heads)
            for m in MARGINS:
                add = {
                    f"one head, margin {m}": regret(g, pick(full, m)),
                    f"cross, margin {m}": 0.5
                    * (regret(g, cross_pick(a, b, m)) + regret(g, cross_pick(b, a, m))),
                    f"mean2, margin {m}": regret(g, pick(0.5 * (a + b), m)),
                }
                for name, value in add.items():
                    rows[name] = rows.get(name, 0.0) + value / seeds
        for name, value in rows.items():
            print(f"  {name}: held-out {value:.2f}")
        print(f"  ({seeds} seeds, {time.time() - t:.0f} s)", flush=True)


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2], int(sys.argv[3]) if len(sys.argv) > 3 else 2)
