"""Issue 33 probe: do the learners fail to fit their labels, or to generalise from them?

On a finished step's DAgger data (labels_<step>.pt), entity heads as smarl-improve fits them
(2 x 256, 6000 Adam steps of 512), each role's regret per decision (the label pick's gain
minus the fit's pick's) on the labels it was fitted on (in-sample) and on labels it was not:

- next round: fitted on every round but the last, scored on the last round's states (the
  states the previous learner drove into: what DAgger meets);
- random: the same sizes, split at random (no shift between the two sets);
- small: the first 3000 labels, in-sample only (can the head memorise them at all?);
- long: next round with 4x the Adam steps;
- half, quarter: next round, fitted on the latest half / quarter of the training labels only.

Targets: the gains clipped to +-250 (smarl-improve's gain_clip=250) or symlog.

    python scripts/trials/fit_limits.py /work/hw/easy_maddpg_s0/entities_h16 2 [splits]
"""

import sys
import time
from pathlib import Path

import torch
from target_transform import fit, load_step, scores, symexp, symlog

from smarl.improve import choice_head, load_run

torch.set_num_threads(1)
TARGETS = {"clip250": (lambda g: g.clamp(-250, 250), lambda y: y), "symlog": (symlog, symexp)}


def main(folder, step, splits):
    data, counts, margin = load_step(folder, step)
    entities = load_run(Path(folder).parent, 1)[1].spec.entity_block  # the run's env's
    n, n_train = counts[-1], counts[-2]
    shuffled = torch.randperm(n, generator=torch.Generator().manual_seed(0))
    cases = {
        "next round": (torch.arange(n_train), torch.arange(n_train, n), 6000),
        "random": (shuffled[:n_train], shuffled[n_train:], 6000),
        "small": (torch.arange(3000), None, 6000),
        "long": (torch.arange(n_train), torch.arange(n_train, n), 24000),
        "half": (torch.arange(n_train - n_train // 2, n_train), torch.arange(n_train, n), 6000),
        "quarter": (torch.arange(n_train - n_train // 4, n_train), torch.arange(n_train, n), 6000),
    }
    for k, role in enumerate(["leader", "follower"][: len(data["obs"])]):
        obs, gains = data["obs"][k], data["gains"][k]
        for case in splits:
            train, val, steps = cases[case]
            base = [
                scores(torch.zeros_like(gains[s]), gains[s], margin)[0]
                for s in (train, val)
                if s is not None
            ]
            print(f"{role}, {case}: base regret in-sample / held-out {base}", flush=True)
            for name, (forward, inverse) in TARGETS.items():
                t = time.time()
                torch.manual_seed(0)
                head = choice_head(obs.shape[1], gains.shape[1], [256, 256], entities)
                fit(obs[train], forward(gains[train]), 0, steps=steps, head=head)
                with torch.no_grad():
                    own = scores(inverse(head(obs[train])), gains[train], margin)[0]
                    held = ""
                    if val is not None:
                        regret = scores(inverse(head(obs[val])), gains[val], margin)[0]
                        held = f"; held-out {regret:.2f}"
                print(f"  {name}: in-sample {own:.2f}{held} ({time.time() - t:.0f} s)", flush=True)


if __name__ == "__main__":
    chosen = sys.argv[3].split(",") if len(sys.argv) > 3 else ["next round", "random", "small"]
    main(sys.argv[1], sys.argv[2], chosen)
