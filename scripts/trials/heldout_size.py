"""Issue 33 probe: does the learner's held-out regret fall with more DAgger labels?

Fits a clip-250 head on the first N labels of a finished step (N: the counts after rounds 3
and 7 and all rounds but the last) and scores each on the last round's states.

    python scripts/trials/heldout_size.py /work/hw/easy_maddpg_s0/improve_clip250_r16 1
"""

import sys

import torch
from target_transform import fit, load_step, scores


def main(folder, step):
    data, counts, margin = load_step(folder, step)
    val = torch.arange(counts[-2], counts[-1])
    sizes = sorted({counts[min(3, len(counts) - 2)], counts[min(7, len(counts) - 2)], counts[-2]})
    for n_train in sizes:
        for k, name in enumerate(("leader", "follower")):
            obs, gains = data["obs"][k], data["gains"][k]
            head = fit(obs[:n_train], gains[:n_train].clamp(-250, 250), seed=0)
            with torch.no_grad():
                r, m, _ = scores(head(obs[val]), gains[val], margin)
            base = scores(torch.zeros_like(gains[val]), gains[val], margin)[0]
            print(
                f"{n_train} labels, {name}: base {base:.2f}, held-out regret {r:.2f}, "
                f"crash-miss {m:.3f}",
                flush=True,
            )


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2])
