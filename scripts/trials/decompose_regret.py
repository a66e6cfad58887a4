"""Issue 33 probe: where does the step-2 learner's held-out regret come from?

One fit as smarl-improve's (entity heads, clip 250, 6000 Adam steps, seed 0) on every DAgger
round but the last, scored on the last round's states: the regret split by the kind of
disagreement with the labels' pick, and the learner's predicted gain of its own picks against
their true gain.

    python scripts/trials/decompose_regret.py /work/hw/easy_maddpg_s0/entities_h16 2
"""

import sys
from pathlib import Path

import torch
from reference_targets import fit
from target_transform import load_step

from smarl.improve import BASE, choice_head, load_run, pick

torch.set_num_threads(1)


def main(folder: str, step: str) -> None:
    data, counts, margin = load_step(folder, step)
    block = load_run(Path(folder).parent, 1)[1].spec.entity_block
    n, n_train = counts[-1], counts[-2]
    train, val = torch.arange(n_train), torch.arange(n_train, n)
    for k in range(len(data["obs"])):
        obs, gains = data["obs"][k], data["gains"][k]
        torch.manual_seed(0)
        head = choice_head(obs.shape[1], gains.shape[1], [256, 256], block)
        fit(head, obs[train], gains[train].clamp(-250, 250), torch.ones_like(gains[train]))
        with torch.no_grad():
            pred = head(obs[val])
        g = gains[val]
        lab, mine = pick(g, margin), pick(pred, margin)
        lab_gain = g.gather(1, (lab % g.shape[1])[:, None])[:, 0]
        my_gain = g.gather(1, (mine % g.shape[1])[:, None])[:, 0]
        regret = lab_gain - my_gain
        print(f"role {k}: held-out regret {regret.mean():.2f}, label gain {lab_gain.mean():.2f}")
        cases = {
            "label base, learner a constant": (lab == BASE) & (mine != BASE),
            "label a constant, learner base": (lab != BASE) & (mine == BASE),
            "both constants, different": (lab != BASE) & (mine != BASE) & (lab != mine),
            "agree": lab == mine,
        }
        for name, m in cases.items():
            crash = (my_gain < -100) & m
            print(
                f"  {name}: {m.float().mean():.3f} of states, regret "
                f"{regret[m].sum() / len(g):.2f} (picks that crash: {crash.float().mean():.4f}, "
                f"their regret {regret[crash].sum() / len(g):.2f})"
            )
        m, held = mine != BASE, lab != BASE
        predicted = pred.gather(1, (mine % g.shape[1])[:, None])[:, 0]
        print(
            f"  the learner's overrides: predicted gain {predicted[m].mean():.2f}, true "
            f"{my_gain[m].mean():.2f}; where the label overrides: the learner's best predicted "
            f"{pred[held, :-1].max(1).values.mean():.2f}, true {lab_gain[held].mean():.2f}"
        )


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2])
