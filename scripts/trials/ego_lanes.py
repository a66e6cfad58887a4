"""Issue 33 probe: do the learners generalise better from an ego-centric lane order?

The entity head (`head=entities`) codes the seen vehicles in the observation's order: the other
learners, then each lane's nearest obstacle in absolute lane order (`per_lane`). So what it
learns of "an obstacle in my lane" at lane 0 does not carry to lane 1. Here each obstacle goes
to a slot by its lane offset from the car, round(relative y * n_lanes) in [-2, 2] (5 slots,
empty ones zero with a presence flag 0), so the head's slots mean "two lanes right" .. "two
lanes left" wherever the car is. Fitted as smarl-improve fits (entity heads, clip 250, 6000 Adam
steps), on every round but the last, scored on the last round's states; mean of `seeds` fits.

    python scripts/trials/ego_lanes.py /work/hw/easy_maddpg_s0/entities_h16 2 [seeds]
"""

import sys
import time
from pathlib import Path

import torch
from reference_targets import fit
from target_transform import load_step, scores

from smarl.improve import choice_head, load_run

torch.set_num_threads(1)
SLOTS = 5  # lane offsets -2 .. 2


def ego(obs, offset, count, width, n_others, n_lanes):
    """Observation -> own features, other learners (+ flag), 5 lane-offset slots (+ flag), rest."""
    end = offset + count * width
    ents = obs[:, offset:end].reshape(len(obs), count, width)
    others, obstacles = ents[:, :n_others], ents[:, n_others:]
    lane = (obstacles[:, :, 1] * n_lanes).round().clamp(-2, 2).long() + 2  # [B, obstacles]
    slots = torch.zeros(len(obs), SLOTS, width + 1)
    rows = torch.arange(len(obs))[:, None].expand_as(lane)
    slots[rows, lane] = torch.cat([obstacles, torch.ones_like(obstacles[:, :, :1])], 2)
    flagged = torch.cat([others, torch.ones_like(others[:, :, :1])], 2)
    ents = torch.cat([flagged, slots], 1).flatten(1)
    block = (offset, n_others + SLOTS, width + 1)
    return torch.cat([obs[:, :offset], ents, obs[:, end:]], 1), block


def main(folder, step, seeds):
    data, counts, margin = load_step(folder, step)
    cfg, env = load_run(Path(folder).parent, 1)[:2]
    block, n_others = env.spec.entity_block, env.spec.n_roles - 1
    n, n_train = counts[-1], counts[-2]
    train, val = torch.arange(n_train), torch.arange(n_train, n)
    for k, role in enumerate(["leader", "follower"][: len(data["obs"])]):
        obs, gains = data["obs"][k], data["gains"][k]
        ego_obs, ego_block = ego(obs, *block, n_others, cfg.env.n_lanes)
        base = scores(torch.zeros_like(gains[val]), gains[val], margin)[0]
        print(f"{role}, step {step}: base held-out {base:.2f}", flush=True)
        for name, x, b in (("lane order", obs, block), ("ego slots", ego_obs, ego_block)):
            t, result = time.time(), torch.zeros(2)
            for seed in range(seeds):
                torch.manual_seed(seed)
                head = choice_head(x.shape[1], gains.shape[1], [256, 256], b)
                fit(
                    head,
                    x[train],
                    gains[train].clamp(-250, 250),
                    torch.ones_like(gains[train]),
                    seed=seed,
                )
                with torch.no_grad():
                    for i, s in enumerate((train, val)):
                        result[i] += scores(head(x[s]), gains[s], margin)[0] / seeds
            print(
                f"  {name}: in-sample {result[0]:.2f} held-out {result[1]:.2f} "
                f"({seeds} fits, {time.time() - t:.0f} s)",
                flush=True,
            )


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2], int(sys.argv[3]) if len(sys.argv) > 3 else 3)
