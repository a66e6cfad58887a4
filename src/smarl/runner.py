"""The generic runner: rollout -> replay buffer -> updates -> evaluation -> logging.

It knows nothing algorithm-specific: it drives any registered :class:`~smarl.algos.Algorithm`
on any registered :class:`~smarl.envs.BatchedEnv` through their interfaces. One iteration steps
all ``num_envs`` copies once (``num_envs`` environment steps); updates are due at the rate
``updates_per_step`` per environment step once ``warmup_steps`` are collected.

Everything a run produces goes into its run folder: TensorBoard events (``tb/``), checkpoints
(``checkpoints/``) and ``summary.json``; Hydra adds the composed config in ``.hydra/``.
"""

from __future__ import annotations

import json
import math
import os
import random
import sys
import time
from collections import deque
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import torch
from omegaconf import DictConfig, OmegaConf
from torch import Tensor
from torch.utils.tensorboard import SummaryWriter
from tqdm import tqdm

from smarl.algos.base import Algorithm, TrainContext
from smarl.buffer import ReplayBuffer
from smarl.config import ConfigError
from smarl.envs.base import BatchedEnv
from smarl.registry import ALGOS, ENVS, load_plugins
from smarl.schedules import make_schedule

EVAL_SEED_OFFSET = 1_000_003  # evaluation episodes use their own, fixed random stream


def _to_object(node: Any) -> Any:
    """A typed dataclass instance from a structured config node (plain objects pass through)."""
    return OmegaConf.to_object(node) if isinstance(node, DictConfig) else node


def validate(cfg: DictConfig) -> None:
    """Reject incompatible runner settings with one clear line each."""
    if cfg.batch_size > cfg.buffer_size:
        raise ConfigError(
            f"batch_size ({cfg.batch_size}) is larger than buffer_size ({cfg.buffer_size})"
        )
    if cfg.num_envs > cfg.buffer_size:
        raise ConfigError(
            f"num_envs ({cfg.num_envs}) is larger than buffer_size ({cfg.buffer_size})"
        )
    for key in ("total_steps", "num_envs", "batch_size", "eval_episodes"):
        if cfg[key] < 1:
            raise ConfigError(f"{key} must be >= 1, got {cfg[key]}")
    if cfg.updates_per_step < 0:
        raise ConfigError(f"updates_per_step must be >= 0, got {cfg.updates_per_step}")


def seed_everything(seed: int) -> None:
    random.seed(seed)
    np.random.seed(seed % 2**32)
    torch.manual_seed(seed)


def make_env(cfg: DictConfig, num_envs: int) -> BatchedEnv:
    env_cfg = _to_object(cfg.env)
    return ENVS.build(env_cfg.name, env_cfg, num_envs=num_envs, device=cfg.device)


def make_algo(cfg: DictConfig, env: BatchedEnv) -> Algorithm:
    ctx = TrainContext(
        spec=env.spec,
        total_steps=int(cfg.total_steps),
        device=torch.device(cfg.device),
        seed=int(cfg.seed),
        schedule=make_schedule(_to_object(cfg.schedule), int(cfg.total_steps)),
    )
    algo_cfg = _to_object(cfg.algo)
    return ALGOS.build(algo_cfg.name, algo_cfg, ctx)


@torch.no_grad()
def evaluate(algo: Algorithm, env: BatchedEnv, seed: int) -> dict[str, Any]:
    """One deterministic (greedy) episode in each copy of ``env``; returns per-role statistics."""
    obs = env.reset(seed=seed)
    n = env.spec.n_roles
    returns = torch.zeros(env.num_envs, n, device=env.device)
    active = torch.ones(env.num_envs, dtype=torch.bool, device=env.device)
    for _ in range(env.spec.episode_length):
        step = env.step(algo.act(obs, explore=False))
        returns += step.reward * active.unsqueeze(1)
        active &= ~step.done
        obs = step.obs
        if not active.any():
            break
    std = returns.std(dim=0) if env.num_envs > 1 else torch.zeros(n)
    return {
        "return_mean": [float(x) for x in returns.mean(dim=0)],
        "return_std": [float(x) for x in std],
        "info": env.evaluation_info(),
    }


class EpisodeTracker:
    """Accumulates per-copy training returns and remembers the last finished episodes."""

    def __init__(self, num_envs: int, n_roles: int, device: torch.device, window: int = 100):
        self.running = torch.zeros(num_envs, n_roles, device=device)
        self.finished: deque[Tensor] = deque(maxlen=window)
        self.episodes = 0

    def add(self, reward: Tensor, done: Tensor) -> None:
        self.running += reward
        if done.any():
            ended = self.running[done]
            self.finished.extend(ended.unbind(0))
            self.episodes += ended.shape[0]
            self.running[done] = 0.0

    def recent_mean(self) -> Tensor | None:
        return torch.stack(list(self.finished)).mean(dim=0) if self.finished else None


class MetricAccumulator:
    """Means of the algorithm's diagnostics between two log writes, without a sync per update."""

    def __init__(self) -> None:
        self.values: dict[str, list[Tensor]] = {}

    def add(self, metrics: dict[str, Tensor]) -> None:
        for key, value in metrics.items():
            self.values.setdefault(key, []).append(torch.as_tensor(value).detach())

    def pop_means(self) -> Iterator[tuple[str, Tensor]]:
        for key, values in self.values.items():
            yield key, torch.stack(values).float().mean(dim=0)
        self.values = {}


class Runner:
    """Trains one algorithm on one env as configured by ``cfg``, writing into ``run_dir``."""

    def __init__(self, cfg: DictConfig, run_dir: str | Path) -> None:
        load_plugins()
        validate(cfg)
        self.cfg = cfg
        self.run_dir = Path(run_dir)
        self.run_dir.mkdir(parents=True, exist_ok=True)
        if cfg.torch_threads > 0:
            torch.set_num_threads(int(cfg.torch_threads))
        seed_everything(int(cfg.seed))
        self.env = make_env(cfg, int(cfg.num_envs))
        self.eval_env = make_env(cfg, int(cfg.eval_episodes))
        self.spec = self.env.spec
        self.names = list(self.spec.names)
        self.algo = make_algo(cfg, self.env)
        buffer_rng = torch.Generator(device=self.env.device)
        buffer_rng.manual_seed(int(cfg.seed) + 1)
        self.buffer = ReplayBuffer(self.spec, int(cfg.buffer_size), cfg.device, buffer_rng)
        self.warmup_rng = torch.Generator(device=self.env.device)
        self.warmup_rng.manual_seed(int(cfg.seed) + 2)
        self.env_steps = 0
        self.updates = 0
        self.episodes = EpisodeTracker(self.env.num_envs, self.spec.n_roles, self.env.device)
        self.metrics = MetricAccumulator()

    # ------------------------------------------------------------------ logging helpers
    def log_per_role(self, writer: SummaryWriter, tag: str, values: Any) -> None:
        values = torch.as_tensor(values, dtype=torch.float32).flatten()
        if values.numel() == 1:
            writer.add_scalar(tag, float(values), self.env_steps)
            return
        for name, value in zip(self.names, values.tolist(), strict=True):
            if not math.isnan(value):
                writer.add_scalar(f"{tag}/{name}", value, self.env_steps)

    def random_actions(self) -> list[Tensor]:
        return [
            torch.rand(self.env.num_envs, d, generator=self.warmup_rng, device=self.env.device)
            * 2.0
            - 1.0
            for d in self.spec.act_dims
        ]

    def save_checkpoint(self) -> Path:
        """Write ``checkpoints/step_<n>.pt`` atomically and keep the last ``keep_checkpoints``."""
        folder = self.run_dir / "checkpoints"
        folder.mkdir(exist_ok=True)
        path = folder / f"step_{self.env_steps:012d}.pt"
        state = {
            "algo": self.algo.state_dict(),
            "env_steps": self.env_steps,
            "updates": self.updates,
            "config": OmegaConf.to_container(self.cfg, resolve=True),
        }
        tmp = path.with_suffix(".tmp")
        torch.save(state, tmp)
        os.replace(tmp, path)  # atomic: a kill never leaves a half-written latest checkpoint
        for old in sorted(folder.glob("step_*.pt"))[: -max(int(self.cfg.keep_checkpoints), 1)]:
            old.unlink()
        return path

    # ------------------------------------------------------------------ the loop
    def train(self) -> dict[str, Any]:
        cfg = self.cfg
        total = int(cfg.total_steps)
        batch_envs = self.env.num_envs
        show_progress = sys.stderr.isatty() if cfg.progress is None else bool(cfg.progress)
        writer = SummaryWriter(log_dir=str(self.run_dir / "tb"))
        next_log = int(cfg.log_interval)
        next_eval = int(cfg.eval_interval) if cfg.eval_interval > 0 else math.inf
        next_ckpt = int(cfg.checkpoint_interval) if cfg.checkpoint_interval > 0 else math.inf
        update_time = 0.0
        steps_at_log, updates_at_log, time_at_log = 0, 0, time.perf_counter()

        obs = self.env.reset(seed=int(cfg.seed))
        start = time.perf_counter()
        bar = tqdm(total=total, disable=not show_progress, unit="step", dynamic_ncols=True)
        while self.env_steps < total:
            self.algo.set_progress(self.env_steps)
            self.algo.observe(obs)
            if self.env_steps < cfg.warmup_steps:
                actions = self.random_actions()
            else:
                actions = self.algo.act(obs, explore=True)
            step = self.env.step(actions)
            self.buffer.add(
                obs, actions, step.reward, step.next_obs, step.terminated, step.next_role
            )
            self.episodes.add(step.reward, step.done)
            obs = step.obs
            self.env_steps += batch_envs
            bar.update(batch_envs)

            # Updates due at the configured rate (fractions carry over between iterations).
            if self.env_steps >= cfg.warmup_steps and len(self.buffer) >= cfg.batch_size:
                learn_steps = self.env_steps - max(int(cfg.warmup_steps), 0)
                due = int(learn_steps * cfg.updates_per_step) - self.updates
                t0 = time.perf_counter()
                for _ in range(due):
                    self.metrics.add(self.algo.update(self.buffer.sample(int(cfg.batch_size))))
                    self.updates += 1
                update_time += time.perf_counter() - t0

            if self.env_steps >= next_log:
                now = time.perf_counter()
                steps_per_s = (self.env_steps - steps_at_log) / max(now - time_at_log, 1e-9)
                updates_per_s = (self.updates - updates_at_log) / max(now - time_at_log, 1e-9)
                steps_at_log, updates_at_log, time_at_log = self.env_steps, self.updates, now
                writer.add_scalar("perf/env_steps_per_s", steps_per_s, self.env_steps)
                writer.add_scalar("perf/updates_per_s", updates_per_s, self.env_steps)
                recent = self.episodes.recent_mean()
                if recent is not None:
                    self.log_per_role(writer, "train/return", recent)
                for key, value in self.metrics.pop_means():
                    self.log_per_role(writer, f"train/{key}", value)
                if recent is not None:
                    pairs = zip(self.names, recent.tolist(), strict=True)
                    bar.set_postfix_str(" ".join(f"{n}={v:.3g}" for n, v in pairs))
                next_log += int(cfg.log_interval)
            if self.env_steps >= next_eval and self.env_steps < total:
                result = evaluate(self.algo, self.eval_env, int(cfg.seed) + EVAL_SEED_OFFSET)
                self.log_per_role(writer, "eval/return", result["return_mean"])
                next_eval += int(cfg.eval_interval)
            if self.env_steps >= next_ckpt and self.env_steps < total:
                self.save_checkpoint()
                next_ckpt += int(cfg.checkpoint_interval)
        bar.close()
        wall = time.perf_counter() - start

        final = evaluate(self.algo, self.eval_env, int(cfg.seed) + EVAL_SEED_OFFSET)
        self.log_per_role(writer, "eval/return", final["return_mean"])
        self.save_checkpoint()
        writer.close()
        summary = {
            "algo": cfg.algo.name,
            "env": cfg.env.name,
            "seed": int(cfg.seed),
            "roles": self.names,
            "env_steps": self.env_steps,
            "updates": self.updates,
            "episodes": self.episodes.episodes,
            "wall_s": round(wall, 3),
            "env_steps_per_s": round(self.env_steps / wall, 2),
            "updates_per_s": round(self.updates / wall, 2),
            "update_s": round(update_time, 3),
            "eval": final,
        }
        (self.run_dir / "summary.json").write_text(json.dumps(summary, indent=2))
        return summary


def train(cfg: DictConfig, run_dir: str | Path) -> dict[str, Any]:
    """Train as configured, writing everything into ``run_dir``; returns the summary."""
    return Runner(cfg, run_dir).train()
