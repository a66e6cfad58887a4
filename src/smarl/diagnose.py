"""Critic diagnostics from a checkpoint's own replay buffer (``smarl-diagnose``).

    smarl-diagnose outputs/runs/<run>[/checkpoints/step_....pt] [--rows 50000]

For the newest ``--rows`` stored transitions it prints, per role: the mean reward, the fraction
of rows that do not bootstrap, the mean TD target ``y`` and critic value ``Q(x, a)`` on the
stored actions, and quantiles of the bootstrap value ``Q'(x', a')`` the targets use; for
position-based envs also the same means over the rows whose agent changed role. What it finds:

* ``Q`` above the returns the rewards allow (e.g. > 0 with rewards <= 0): overestimation;
* a heavy upper tail of ``Q'`` (99.9% quantile far above the median): a critic extrapolating
  on next states it is never trained on (see ``algo.critic.bound_bootstrap``);
* ``y`` and ``Q`` apart on average: the critic lags its targets.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

import torch

from smarl.buffer import Batch, ReplayBuffer
from smarl.config import typed_config
from smarl.evaluate import find_checkpoint

QUANTILES = (0.01, 0.5, 0.99, 0.999)


def newest_rows(path: str | Path, rows: int) -> tuple[Any, Batch, dict[str, Any]]:
    """The algorithm of a run's checkpoint (``path``: the run folder or a checkpoint file) with
    its trained state, the newest ``rows`` transitions of the checkpoint's replay buffer, and
    the checkpoint's state dict."""
    from smarl.runner import make_algo, make_env

    _, state = find_checkpoint(path)
    cfg = typed_config(state["config"])
    env = make_env(cfg, 1)
    algo = make_algo(cfg, env)
    algo.load_state_dict(state["algo"])
    buffer = ReplayBuffer(env.spec, int(cfg.buffer_size), "cpu", store_discount=int(cfg.n_step) > 1)
    buffer.load_state_dict(state["buffer"])
    index = torch.arange(max(0, len(buffer) - rows), len(buffer))
    return algo, buffer.gather(index), state


@torch.no_grad()
def critic_diagnostics(path: str | Path, rows: int = 50_000) -> dict[str, Any]:
    """The figures listed in the module docstring, per role name, as plain numbers."""
    algo, batch, state = newest_rows(path, rows)
    estimates = algo.critic_estimates(batch)
    target, q, q_next = estimates["target"], estimates["q"], estimates["q_next"]
    levels = torch.tensor(QUANTILES)
    out: dict[str, Any] = {"rows": len(batch.reward), "env_steps": int(state["loop"]["env_steps"])}
    for k, name in enumerate(algo.spec.names):
        role: dict[str, Any] = {
            "reward_mean": batch.reward[:, k].mean().item(),
            "no_bootstrap": batch.done[:, k].mean().item(),
            "target_mean": target[:, k].mean().item(),
            "q_mean": q[k].mean().item(),
            "q_next_quantiles": dict(
                zip(QUANTILES, torch.quantile(q_next[k], levels).tolist(), strict=True)
            ),
            "q_next_max": q_next[k].max().item(),
        }
        if batch.next_role is not None:
            swapped = batch.next_role[:, k] != k
            role["swapped_rows"] = swapped.float().mean().item()
            if swapped.any():
                role["swapped_target_mean"] = target[swapped, k].mean().item()
                role["swapped_q_mean"] = q[k][swapped].mean().item()
        out[name] = role
    return out


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(prog="smarl-diagnose", description=__doc__.splitlines()[0])
    parser.add_argument("path", help="a run folder (its newest checkpoint) or a checkpoint file")
    parser.add_argument("--rows", type=int, default=50_000, help="newest replay rows to use")
    args = parser.parse_args(argv)
    torch.set_num_threads(1)
    try:
        figures = critic_diagnostics(args.path, args.rows)
    except NotImplementedError as err:
        raise SystemExit(f"smarl-diagnose: error: {err}") from None
    print(f"{figures.pop('rows')} replay rows, checkpoint at env step {figures.pop('env_steps')}")
    for name, role in figures.items():
        quantiles = ", ".join(f"{p:g}: {v:.1f}" for p, v in role.pop("q_next_quantiles").items())
        print(f"{name}: " + ", ".join(f"{key} {value:.3f}" for key, value in role.items()))
        print(f"{' ' * len(name)}  Q'(x', a') quantiles {quantiles}")


if __name__ == "__main__":
    main()
