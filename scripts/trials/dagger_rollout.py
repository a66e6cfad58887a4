"""DAgger on the rollout policy (a probe, not a learner; issue 33): is the rollout policy's
crash-free passing lost in cloning by compounding error (which DAgger removes) or by what a
network can represent? The expert is the rollout policy of 908ad1b: every K steps each copy
tries 9 constant actions (throttle, steer in {-1, 0, 1}) held K steps and then pi (the trained
following actor) for H steps, from copies of its state, and keeps pi unless the best beats pi's
own K steps by MARGIN (class 9 = pi). The learner is a 2 x 256 classifier over those 10 choices
that, like the expert, decides every K steps and holds its choice (a constant action, or pi)
for K steps. Round 0 follows the expert; every later round follows the learner alone, labels
every decision state it visits with the expert's choice, aggregates, and refits.

With "gains" the learner instead regresses all 10 choices' gains over pi (the expert's own
branch returns) and picks as the expert does: cost-sensitive, so its errors where a choice
crashes weigh more than between near-equal choices.

With --base the choices improve on earlier learners (saved with --save) instead of pi: the
next step of policy iteration.

usage: python dagger_rollout.py RUN_DIR ROUNDS [FIT_STEPS] [classes|gains] [--save F] [--base F...]"""

import argparse

import torch

torch.set_num_threads(1)
torch.manual_seed(0)  # the fits' batches
from smarl.config import typed_config  # noqa: E402
from smarl.evaluate import find_checkpoint  # noqa: E402
from smarl.runner import make_algo, make_env  # noqa: E402

parser = argparse.ArgumentParser()
parser.add_argument("run_dir")
parser.add_argument("rounds", type=int)
parser.add_argument("fit", type=int, nargs="?", default=3000)
parser.add_argument("mode", nargs="?", default="classes", choices=["classes", "gains"])
parser.add_argument("--save", help="save the final learner here")
parser.add_argument("--base", nargs="*", default=[], help="earlier learners, oldest first: "
                    "the policy the choices improve on (class 9) instead of the actor pi")
args = parser.parse_args()
_, state = find_checkpoint(args.run_dir)
ROUNDS, FIT = args.rounds, args.fit
GAINS = args.mode == "gains"  # learn every choice's gain, pick the best
CLIP = 50.0
cfg = typed_config(state["config"])
B, K, H, GAMMA, MARGIN, T = 128, 8, 40, 0.99, 0.5, 240
env = make_env(cfg, B)
algo = make_algo(cfg, env)
algo.load_state_dict(state["algo"])
actor = algo.actors[0]
grid = torch.tensor([[a, s] for a in (-1.0, 0.0, 1.0) for s in (-1.0, 0.0, 1.0)])
PI = 9


def pi(obs):
    with torch.no_grad():
        return actor(obs[0])


BASES = []  # loaded after new_clf is defined


def resolve(obs, cls):
    """Class 9 ("the base policy's choice") resolved through the bases, newest first; what is
    still 9 at the bottom is the actor pi."""
    for base in reversed(BASES):
        with torch.no_grad():
            cls = torch.where(cls == PI, choice(base(obs[0])), cls)
    return cls


def act(obs, cls):
    return torch.where((cls < PI)[:, None], grid[cls.clamp(max=8)], pi(obs))


def snapshot():
    return {"generator": env.generator.get_state(), "highway": vars(env.state.clone())}


def branch(snap, held, stream=7):
    env.load_state_dict(snap)
    env.generator.manual_seed(int(snap["highway"]["t"][0]) + stream)  # not the episode's
    obs = env.observe()
    ret, alive = torch.zeros(B), torch.ones(B, dtype=torch.bool)
    for t in range(K + H):
        if held is not None and t < K:
            a = held
        else:
            if t % K == 0:  # the base policy decides every K steps, as the learner does
                follow = resolve(obs, torch.full((B,), PI))
            a = act(obs, follow)
        st = env.step([a])
        ret += alive * GAMMA**t * st.reward[:, 0]
        alive &= ~(st.terminated.any(1) | st.truncated)
        obs = st.obs
    return ret


def expert_gains(snap, stream=7):
    """[B, 10]: each choice's discounted return over K + H steps minus pi's (class 9: 0)."""
    base = branch(snap, None, stream)
    gains = torch.stack([branch(snap, g.expand(B, 2).clone(), stream) for g in grid]) - base
    return torch.cat([gains.T, torch.zeros(B, 1)], 1)


def choice(gains):
    best_gain, best = gains[:, :PI].max(1)
    return torch.where(best_gain > MARGIN, best, torch.full_like(best, PI))


def new_clf(n_obs):
    return torch.nn.Sequential(
        torch.nn.Linear(n_obs, 256), torch.nn.ReLU(),
        torch.nn.Linear(256, 256), torch.nn.ReLU(), torch.nn.Linear(256, 10),
    )


def episode(seed, choose, label):
    """One episode of B copies; every K steps `choose(obs, snap)` gives each copy's class;
    with `label`, the visited decision states and the expert's classes come back too."""
    obs = env.reset(seed=seed)
    ret, alive = torch.zeros(B), torch.ones(B, dtype=torch.bool)
    crash = torch.zeros(B, dtype=torch.bool)
    speed, data_o, data_c = [], [], []
    for t0 in range(0, T, K):
        snap = snapshot()
        expert = expert_gains(snap) if label else None
        env.load_state_dict(snap)
        obs = env.observe()
        cls = choose(obs, expert)
        if label and t0 == 8 * K and STREAMS:  # how far the labels depend on the branch stream
            other = choice(expert_gains(snap, stream=8))
            same = (other == choice(expert))[alive].float().mean().item()
            print(f"  labels agree across two branch streams: {same:.3f}", flush=True)
            env.load_state_dict(snap)
            obs = env.observe()
        if label:
            data_o.append(obs[0][alive]), data_c.append(expert[alive])
        cls = resolve(obs, cls)
        for _ in range(K):
            st = env.step([act(obs, cls)])
            ret += alive * st.reward[:, 0]
            crash |= alive & st.info["crashed"][:, 0]
            speed.append(env.state.speed[:, 0][alive].mean())
            alive &= ~(st.terminated.any(1) | st.truncated)
            obs = st.obs
    result = (ret.mean().item(), crash.float().mean().item(), torch.stack(speed).nanmean().item())
    return result, (torch.cat(data_o), torch.cat(data_c)) if label else None


def fit(clf, o, g):
    """Cross-entropy on the expert's choices, or (GAINS) MSE on all 10 gains clipped to
    [-CLIP, CLIP]; the accuracy is on the choices, the regret is the expert's gain of its
    choice minus that of the learner's."""
    opt = torch.optim.Adam(clf.parameters(), lr=1e-3)
    c = choice(g)
    for _ in range(FIT):
        idx = torch.randint(len(o), (512,))
        if GAINS:
            loss = ((clf(o[idx]) - g[idx].clamp(-CLIP, CLIP)) ** 2).mean()
        else:
            loss = torch.nn.functional.cross_entropy(clf(o[idx]), c[idx])
        opt.zero_grad()
        loss.backward()
        opt.step()
    with torch.no_grad():
        mine = pick(clf(o))
        acc = (mine == c).float().mean().item()
        regret = (g.gather(1, c[:, None]) - g.gather(1, mine[:, None])).mean().item()
    return loss.item(), acc, regret


def pick(out):
    return choice(out) if GAINS else out.argmax(1)


def learner(clf):
    def choose(obs, expert):
        with torch.no_grad():
            return pick(clf(obs[0]))

    return choose


for path in args.base:
    BASES.append(new_clf(env.observe()[0].shape[1]))
    BASES[-1].load_state_dict(torch.load(path))
STREAMS = True
(r, crash, v), data = episode(0, lambda obs, expert: choice(expert), label=True)
STREAMS = False
print(f"round 0 (expert drives): return {r:.1f}, crash {crash:.2f}, {v:.1f} m/s", flush=True)
obs_all, cls_all = data
clf = new_clf(obs_all.shape[1])
for rnd in range(1, ROUNDS + 1):
    loss, acc, regret = fit(clf, obs_all, cls_all)
    evals = [episode(1000 + s, learner(clf), label=False)[0] for s in (0, 1)]
    ev = " / ".join(f"{r:.1f} (crash {c:.2f}, {v:.1f} m/s)" for r, c, v in evals)
    print(f"fit {rnd - 1}: {len(obs_all)} labels, loss {loss:.3f}, accuracy {acc:.3f}, regret {regret:.2f}; learner alone: {ev}", flush=True)
    (r, crash, v), (o, c) = episode(rnd, learner(clf), label=True)
    print(f"round {rnd} (learner drives, expert labels): return {r:.1f}, crash {crash:.2f}, pi-class share {(choice(c) == PI).float().mean():.2f}", flush=True)
    obs_all, cls_all = torch.cat([obs_all, o]), torch.cat([cls_all, c])
loss, acc, regret = fit(clf, obs_all, cls_all)
evals = [episode(1000 + s, learner(clf), label=False)[0] for s in (0, 1)]
ev = " / ".join(f"{r:.1f} (crash {c:.2f}, {v:.1f} m/s)" for r, c, v in evals)
print(f"final fit: {len(obs_all)} labels, loss {loss:.3f}, accuracy {acc:.3f}, regret {regret:.2f}; learner alone: {ev}", flush=True)
if args.save:
    torch.save(clf.state_dict(), args.save)
