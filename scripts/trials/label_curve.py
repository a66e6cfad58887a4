"""Issue 33 probe: how fast does the step-2 learner's held-out regret fall with its labels?

Entity heads as smarl-improve fits them (clip 250, 6000 Adam steps), fitted on the latest
1/8, 1/4, 1/2 and all of the training labels (every DAgger round but the last) and scored on
the last round's states; mean and spread of `seeds` fits per size (one fit varies by about 0.3).

    python scripts/trials/label_curve.py /work/hw/easy_maddpg_s0/entities_h16 2 [seeds]
"""

import sys
import time
from pathlib import Path

import torch
from reference_targets import fit
from target_transform import load_step, scores

from smarl.improve import choice_head, load_run

torch.set_num_threads(1)


def main(folder: str, step: str, seeds: int) -> None:
    data, counts, margin = load_step(folder, step)
    block = load_run(Path(folder).parent, 1)[1].spec.entity_block
    n, n_train = counts[-1], counts[-2]
    val = torch.arange(n_train, n)
    for k, role in enumerate(["leader", "follower"][: len(data["obs"])]):
        obs, gains = data["obs"][k], data["gains"][k]
        base = scores(torch.zeros_like(gains[val]), gains[val], margin)[0]
        print(f"{role}, step {step}: base held-out {base:.2f}", flush=True)
        for share in (8, 4, 2, 1):
            t, train = time.time(), torch.arange(n_train - n_train // share, n_train)
            regrets = []
            for seed in range(seeds):
                torch.manual_seed(seed)
                head = choice_head(obs.shape[1], gains.shape[1], [256, 256], block)
                target = gains[train].clamp(-250, 250)
                fit(head, obs[train], target, torch.ones_like(target), seed=seed)
                with torch.no_grad():
                    regrets.append(scores(head(obs[val]), gains[val], margin)[0])
            r = torch.tensor(regrets)
            print(
                f"  latest 1/{share} ({len(train)} labels): held-out {r.mean():.2f} "
                f"(min {r.min():.2f}, max {r.max():.2f}; {time.time() - t:.0f} s)",
                flush=True,
            )


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2], int(sys.argv[3]) if len(sys.argv) > 3 else 3)
