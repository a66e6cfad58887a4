"""Issue 33 probe: does step 2's learner fail because its targets carry step 1's decisions?

At step s >= 2 every label is a gain over the base branch, which holds the step below's
decision d1(s) (a constant action or the actor's). Where d1 switches between neighbouring
states, every column of the target jumps with it, so the head must learn the step below's
decision boundaries on top of the choices' values. d1 is known at run time (the step below's
heads), so it need not be learned. Three fits on the same split (entity heads, clip 250, 6000
Adam steps, as smarl-improve):

- gains: today's (targets relative to the base branch);
- input: the same targets, one-hot d1 appended to the observation;
- reference: targets relative to the constants' mean (no d1 in them); the actor's column
  fitted only where d1 is the actor; the gain over the base read as P[c] - P[d1];
- asym: today's targets clipped to [-30, 250] instead of +-250 (how much worse than the base
  a choice is does not matter below some point; the fine gains between safe choices do).

    python scripts/trials/reference_targets.py /work/hw/easy_maddpg_s0/entities_h16 2 \
        [variants, default gains,input,reference] [seeds, default 1] [splits: next,random]
"""

import sys
import time
from pathlib import Path

import torch
from target_transform import load_step, scores

from smarl.improve import BASE, choice_head, load_run, pick

torch.set_num_threads(1)
CLIP = 250.0


def fit(head, obs, target, mask, steps=6000, batch=512, lr=1e-3, seed=0):
    g = torch.Generator().manual_seed(seed)
    opt = torch.optim.Adam(head.parameters(), lr=lr)
    for _ in range(steps):
        idx = torch.randint(len(obs), (batch,), generator=g)
        err = (head(obs[idx]) - target[idx]).pow(2) * mask[idx]
        loss = err.sum() / mask[idx].sum()
        opt.zero_grad()
        loss.backward()
        opt.step()
    return head


def main(folder, step, variants, seeds, chosen):
    data, counts, margin = load_step(folder, step)
    entities = load_run(Path(folder).parent, 1)[1].spec.entity_block
    below = torch.load(f"{folder}/step_{int(step) - 1}.pt")
    n, n_train = counts[-1], counts[-2]
    shuffled = torch.randperm(n, generator=torch.Generator().manual_seed(0))
    splits = {
        "next": (torch.arange(n_train), torch.arange(n_train, n)),
        "random": (shuffled[:n_train], shuffled[n_train:]),
    }
    splits = {name: splits[name] for name in chosen}
    for k, role in enumerate(["leader", "follower"][: len(data["obs"])]):
        obs, gains = data["obs"][k], data["gains"][k]
        n_choices = gains.shape[1]
        head1 = choice_head(obs.shape[1], n_choices, [256, 256], entities)
        head1.load_state_dict(below[k])
        with torch.no_grad():
            d1 = pick(head1(obs), margin)
        col = torch.where(d1 == BASE, n_choices - 1, d1)
        held = d1 != BASE
        zero = gains[held].gather(1, d1[held, None]).abs().max() if held.any() else 0.0
        print(
            f"{role}: {n} labels; d1 a constant in {held.float().mean():.2f} of states "
            f"(their column's gain, max abs: {float(zero):.3f})",
            flush=True,
        )
        clipped = gains.clamp(-CLIP, CLIP)
        reference = clipped - clipped[:, :-1].mean(1, keepdim=True)
        mask_ref = torch.ones_like(gains)
        mask_ref[held, -1] = 0.0  # the actor's column is only labelled where d1 is the actor
        one_hot = torch.nn.functional.one_hot(col, n_choices).float()
        for split, (train, val) in splits.items():
            base = scores(torch.zeros_like(gains[val]), gains[val], margin)[0]
            line = [f"  {split}: base {base:.2f}"]
            for name in variants:
                t = time.time()
                x = torch.cat([obs, one_hot], 1) if name == "input" else obs
                target = {"reference": reference, "asym": gains.clamp(-30, CLIP)}.get(name, clipped)
                mask = mask_ref if name == "reference" else torch.ones_like(gains)
                result = torch.zeros(2)
                for seed in range(seeds):
                    torch.manual_seed(seed)
                    head = choice_head(x.shape[1], n_choices, [256, 256], entities)
                    fit(head, x[train], target[train], mask[train], seed=seed)
                    with torch.no_grad():
                        for i, s in enumerate((train, val)):
                            pred = head(x[s])
                            if name == "reference":  # gain over the base: P[c] - P[d1]
                                pred = pred - pred.gather(1, col[s, None])
                            result[i] += scores(pred, gains[s], margin)[0] / seeds
                line.append(
                    f"{name} in-sample {result[0]:.2f} held-out {result[1]:.2f} "
                    f"({seeds} fits, {time.time() - t:.0f} s)"
                )
                print("; ".join(line), flush=True)
                line = ["   "]


if __name__ == "__main__":
    args = sys.argv[1:] + [None] * 3
    variants = (args[2] or "gains,input,reference").split(",")
    main(args[0], args[1], variants, int(args[3] or 1), (args[4] or "next,random").split(","))
