"""Issue 33 probe: does averaging several fits' heads lower the learner's held-out regret?

One fit's held-out regret varies by about 0.3 with its seed, and in `pick_bias.py` the mean
of two heads fitted on half the labels each beat one head on all of them for the follower
(4.43 against 4.69). Here M heads are fitted on all the training labels (the rounds before
the last), each with its own seed (initialisation and batches), and their predicted gains
averaged before smarl-improve's pick (margin 0.5). Scored by held-out regret per decision on
the last round's states; `seeds` independent ensembles each.

    python scripts/trials/ensemble_heads.py /work/hw/easy_maddpg_s0/entities_h16 2 [seeds] [M]
"""

import sys
import time
from pathlib import Path

import torch
from pick_bias import fitted, regret
from target_transform import load_step

from smarl.improve import BASE, load_run, pick

torch.set_num_threads(1)


def main(folder: str, step: str, seeds: int, members: int) -> None:
    data, counts, margin = load_step(folder, step)
    block = load_run(Path(folder).parent, 1)[1].spec.entity_block
    n, n_train = counts[-1], counts[-2]
    train, val = torch.arange(n_train), torch.arange(n_train, n)
    print(f"# {n_train} training labels, {n - n_train} held out")
    sizes = [m for m in (1, 2, 3, 4, 6, 8) if m <= members]
    for k, role in enumerate(["leader", "follower"][: len(data["obs"])]):
        obs, gains = data["obs"][k], data["gains"][k]
        g = gains[val]
        print(f"{role}, step {step}: base held-out {regret(g, torch.full((len(g),), BASE)):.2f}")
        scores = {m: [] for m in sizes}
        t = time.time()
        for seed in range(seeds):
            heads = [
                fitted(obs[train], gains[train], block, 100 * seed + j) for j in range(members)
            ]
            with torch.no_grad():
                preds = [head(obs[val]) for head in heads]
            for m in sizes:
                scores[m].append(regret(g, pick(torch.stack(preds[:m]).mean(0), margin)))
        for m, values in scores.items():
            v = torch.tensor(values)
            spread = f" +- {v.std():.2f}" if len(v) > 1 else ""
            print(f"  mean of {m} heads: held-out {v.mean():.2f}{spread}")
        print(f"  ({seeds} ensembles, {time.time() - t:.0f} s)", flush=True)


if __name__ == "__main__":
    args = sys.argv[1:]
    main(
        args[0], args[1], int(args[2]) if len(args) > 2 else 3, int(args[3]) if len(args) > 3 else 4
    )
