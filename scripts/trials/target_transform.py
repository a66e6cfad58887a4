"""Issue 33 probe: does the learners' regression target decide whether they foresee crashes?

Reads a finished step's DAgger data (labels_<step>.pt, rounds.csv), fits each role's learner
on every round's labels but the last and scores it on the last round's (states the previous
learner drove into): held-out regret per decision, and the crash-miss rate (decisions whose
pick's window crashes, gain < -100, where a choice that does not crash was labelled).

    python scripts/trials/target_transform.py /work/hw/easy_maddpg_s0/probe_labels2 1
"""

import csv
import sys
import time

import torch

from smarl.improve import ImproveConfig, choice_head, pick

torch.set_num_threads(1)
CRASH = -100.0  # a window gain below this is a crash (a crash costs about -220)


def symlog(x):
    return torch.sign(x) * torch.log1p(x.abs())


def symexp(x):
    return torch.sign(x) * torch.expm1(x.abs())


TARGETS = {  # name: (forward transform of the gains, inverse of the head's output)
    "clip50": (lambda g: g.clamp(-50, 50), lambda y: y),
    "clip250": (lambda g: g.clamp(-250, 250), lambda y: y),
    "symlog": (symlog, symexp),
}


def scores(pred, gains, margin):
    col = lambda d: (d % gains.shape[1])[:, None]  # noqa: E731
    labels, mine = pick(gains, margin), pick(pred, margin)
    chosen = gains.gather(1, col(mine)).squeeze(1)
    regret = gains.gather(1, col(labels)).squeeze(1) - chosen
    safe = gains.max(1).values > CRASH
    miss = ((chosen < CRASH) & safe).float().mean()
    return float(regret.mean()), float(miss), float((mine != -1).float().mean())


def load_step(folder, step):
    """A finished step's DAgger data (labels_<step>.pt), its label count after every round
    (rounds.csv) and smarl-improve's default margin."""
    rows = csv.DictReader(open(f"{folder}/rounds.csv"))
    counts = [int(r["labels"]) for r in rows if r["step"] == step]
    return torch.load(f"{folder}/labels_{step}.pt"), counts, ImproveConfig().margin


def fit(obs, target, seed, steps=6000, batch=512, lr=1e-3, head=None):
    """Regress ``target`` by MSE (smarl-improve's fit); a 2 x 256 head unless given."""
    g = torch.Generator().manual_seed(seed)
    if head is None:
        torch.manual_seed(seed)
        head = choice_head(obs.shape[1], target.shape[1], [256, 256])
    opt = torch.optim.Adam(head.parameters(), lr=lr)
    for _ in range(steps):
        idx = torch.randint(len(obs), (batch,), generator=g)
        loss = (head(obs[idx]) - target[idx]).pow(2).mean()
        opt.zero_grad()
        loss.backward()
        opt.step()
    return head


def ensemble(obs, target, members=5):
    """Five heads from different initialisations and batch orders: [members, B, C] gains."""
    heads = [fit(obs, target, seed) for seed in range(members)]
    return lambda o: torch.stack([h(o) for h in heads])


def main(folder, step, seeds=2, only=None):
    data, counts, margin = load_step(folder, step)
    train, val = torch.arange(counts[-2]), torch.arange(counts[-2], counts[-1])
    print(f"labels per round {counts}; train {len(train)}, validate {len(val)}")
    for k, name in enumerate(("leader", "follower")):
        obs, gains = data["obs"][k], data["gains"][k]
        crash = (gains[val] < CRASH).float().mean()
        r, m, o = scores(torch.zeros_like(gains[val]), gains[val], margin)
        print(f"{name}: {crash:.3f} of held-out choices crash; base: regret {r:.2f}, miss {m:.3f}")
        if only == "ensemble":  # five clip250 heads; pick by mean - k std (pessimism)
            head = ensemble(obs[train], gains[train].clamp(-250, 250))
            with torch.no_grad():
                members = head(obs[val])
            for k in (0.0, 0.5, 1.0, 2.0):
                pred = members.mean(0) - k * members.std(0)
                pred[:, -1] = members.mean(0)[:, -1]  # the base's gain is 0 by definition
                r, m, o = scores(pred, gains[val], margin)
                print(
                    f"  5 heads, clip250, mean - {k} std: held-out regret {r:.2f}, "
                    f"crash-miss {m:.3f}, overrides {o:.2f}",
                    flush=True,
                )
            continue
        for tname, (forward, inverse) in TARGETS.items():
            t = time.time()
            fits = []
            for seed in range(seeds):
                head = fit(obs[train], forward(gains[train]), seed)
                with torch.no_grad():
                    fits.append(scores(inverse(head(obs[val])), gains[val], margin))
            r, m, o = (sum(x) / seeds for x in zip(*fits, strict=True))
            print(
                f"  {tname}: held-out regret {r:.2f}, crash-miss {m:.3f}, overrides {o:.2f} "
                f"({time.time() - t:.0f} s)",
                flush=True,
            )


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2], only=sys.argv[3] if len(sys.argv) > 3 else None)
