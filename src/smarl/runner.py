"""The generic runner: rollout -> replay buffer -> updates -> evaluation -> logging.

It knows nothing algorithm-specific: it drives any registered :class:`~smarl.algos.Algorithm`
on any registered :class:`~smarl.envs.BatchedEnv` through their interfaces. One iteration steps
all ``num_envs`` copies once (``num_envs`` environment steps); updates are due at the rate
``updates_per_step`` per environment step once ``warmup_steps`` are collected.

Everything a run produces goes into its run folder: TensorBoard events (``tb/``, with the
HParams summary in ``tb/hparams``), checkpoints (``checkpoints/``) and ``summary.json``; Hydra
adds the composed config in ``.hydra/``.

Resuming is exact: a checkpoint (written at the end of a loop iteration) holds everything the
rest of the run depends on (:meth:`Runner.state_dict`), so a run killed after a checkpoint and
resumed from it ends with the same summary, bit for bit on CPU, as one never interrupted.
"""

from __future__ import annotations

import json
import math
import os
import random
import shutil
import socket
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
from smarl.checkpoint import (
    CHECKPOINT_DIR,
    capture_rng,
    check_same_run,
    load_latest,
    restore_rng,
    save_checkpoint,
)
from smarl.config import RESUME_FREE_KEYS, ConfigError, config_container
from smarl.envs.base import BatchedEnv, Step
from smarl.nstep import NStepWindow, StepRecord
from smarl.registry import ALGOS, ENVS
from smarl.schedules import make_schedule

EVAL_SEED_OFFSET = 1_000_003  # evaluation episodes use their own, fixed random stream
# summary.json fields that depend on the machine and the clock, not on the seed: everything
# else in a summary is reproduced exactly by a rerun or a resumed run.
VOLATILE_SUMMARY_KEYS = ("wall_s", "env_steps_per_s", "updates_per_s", "update_s", "process")
STATE_VERSION = 1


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
    for key in (
        "total_steps",
        "num_envs",
        "batch_size",
        "eval_episodes",
        "keep_checkpoints",
        "n_step",
    ):
        if cfg[key] < 1:
            raise ConfigError(f"{key} must be >= 1, got {cfg[key]}")
    if cfg.updates_per_step < 0:
        raise ConfigError(f"updates_per_step must be >= 0, got {cfg.updates_per_step}")
    for key in ("log_interval", "eval_interval", "checkpoint_interval"):
        if cfg[key] < 0 or (key == "log_interval" and cfg[key] == 0):
            raise ConfigError(f"{key} must be {'>= 1' if key == 'log_interval' else '>= 0'}")
    groups = OmegaConf.select(cfg, "algo.exploration.groups", default=0)
    if groups and cfg.num_envs % groups:  # parameter noise: each group a block of copies
        raise ConfigError(
            f"algo.exploration.groups ({groups}) must divide num_envs ({cfg.num_envs})"
        )
    check_device(str(cfg.device))


def check_device(device: str) -> None:
    """``device`` names a device this machine and this torch build can use (one line if not)."""
    try:
        kind = torch.device(device).type
    except RuntimeError as err:
        raise ConfigError(f"device={device!r} is not a torch device ({err})") from None
    if kind == "cuda" and not torch.cuda.is_available():
        why = "this torch build has no CUDA" if torch.version.cuda is None else "no GPU is visible"
        raise ConfigError(f"device={device!r}: {why} (torch {torch.__version__}); use device=cpu")
    if kind == "cuda" and (index := torch.device(device).index) is not None:
        if index >= torch.cuda.device_count():
            raise ConfigError(
                f"device={device!r}: only {torch.cuda.device_count()} CUDA device(s) visible"
            )
    if kind not in ("cpu", "cuda"):
        raise ConfigError(f"device={device!r} is not supported; valid: cpu, cuda, cuda:<index>")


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
def evaluate(
    algo: Algorithm, env: BatchedEnv, seed: int, frames: list[np.ndarray] | None = None
) -> dict[str, Any]:
    """One deterministic (greedy) episode in each copy of ``env``; returns per-role statistics.

    With ``frames`` given, ``env.render(0)`` of copy 0 is appended at the start and after every
    step while its episode runs (its terminal state is not shown: a finished copy has already
    been reset when ``step`` returns).
    """
    obs = env.reset(seed=seed)
    n = env.spec.n_roles
    returns = torch.zeros(env.num_envs, n, device=env.device)
    active = torch.ones(env.num_envs, dtype=torch.bool, device=env.device)
    length = torch.zeros(env.num_envs, device=env.device)  # steps of each copy's episode
    if frames is not None:
        frames.append(env.render(0))
    for _ in range(env.spec.episode_length):
        step = env.step(algo.act(obs, explore=False))
        returns += step.reward * active.unsqueeze(1)
        length += active
        active &= ~step.done
        obs = step.obs
        if frames is not None and bool(active[0]):
            frames.append(env.render(0))
        if not active.any():
            break
    std = returns.std(dim=0) if env.num_envs > 1 else torch.zeros(n)
    return {
        "return_mean": [float(x) for x in returns.mean(dim=0)],
        "return_std": [float(x) for x in std],
        # short episodes flag policies that end episodes early (a crash ends the highway's)
        "episode_length_mean": float(length.mean()),
        "info": env.evaluation_info(),
    }


class EpisodeTracker:
    """Accumulates per-copy training returns and remembers the last finished episodes."""

    def __init__(self, num_envs: int, n_roles: int, device: torch.device, window: int = 100):
        self.running = torch.zeros(num_envs, n_roles, device=device)
        self.finished: deque[Tensor] = deque(maxlen=window)
        self.episodes = 0

    def add(self, reward: Tensor, done: Tensor) -> Tensor | None:
        """Adds a step; returns the returns ``[k, n_roles]`` of the episodes it ended, if any."""
        self.running += reward
        if not done.any():
            return None
        ended = self.running[done]
        self.finished.extend(ended.unbind(0))
        self.episodes += ended.shape[0]
        self.running[done] = 0.0
        return ended

    def recent_mean(self) -> Tensor | None:
        return torch.stack(list(self.finished)).mean(dim=0) if self.finished else None

    def state_dict(self) -> dict[str, Any]:
        finished = (
            torch.stack(list(self.finished))
            if self.finished
            else self.running.new_zeros(0, self.running.shape[1])
        )
        return {"running": self.running.clone(), "finished": finished, "episodes": self.episodes}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.running = state["running"].to(self.running.device).clone()
        self.finished.clear()
        self.finished.extend(state["finished"].to(self.running.device).unbind(0))
        self.episodes = int(state["episodes"])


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

    def state_dict(self) -> dict[str, Tensor]:
        return {key: torch.stack(values) for key, values in self.values.items()}

    def load_state_dict(self, state: dict[str, Tensor], device: str | torch.device = "cpu") -> None:
        """Restore the window's values onto ``device`` (checkpoints are read onto the CPU)."""
        self.values = {key: list(stacked.to(device).unbind(0)) for key, stacked in state.items()}


class RateMeter:
    """Env steps and updates per second of wall time since the last :meth:`tick`."""

    def __init__(self, env_steps: int, updates: int) -> None:
        self.env_steps, self.updates, self.time = env_steps, updates, time.perf_counter()

    def tick(self, env_steps: int, updates: int) -> tuple[float, float]:
        now = time.perf_counter()
        elapsed = max(now - self.time, 1e-9)
        rates = (env_steps - self.env_steps) / elapsed, (updates - self.updates) / elapsed
        self.env_steps, self.updates, self.time = env_steps, updates, now
        return rates


def _json_number(value: float) -> float | None:
    """JSON has no NaN: roles a diagnostic does not apply to (SMARL's L_f of a follower) -> null."""
    return None if math.isnan(value) else value


def _compact(obj: Any) -> Any:
    """Copy tensors that view a larger storage (replay rows up to ``size``, observation splits),
    so a checkpoint holds only the data, not the whole preallocated storage."""
    if isinstance(obj, Tensor):
        return obj.clone() if obj.untyped_storage().nbytes() > obj.nbytes else obj
    if isinstance(obj, dict):
        return {key: _compact(value) for key, value in obj.items()}
    if isinstance(obj, list | tuple):
        return type(obj)(_compact(value) for value in obj)
    return obj


def hyperparameters(cfg: DictConfig) -> dict[str, Any]:
    """The run's settings as flat ``key -> int | float | str | bool`` for TensorBoard HParams."""
    flat: dict[str, Any] = {}

    def visit(prefix: str, node: Any) -> None:
        if isinstance(node, dict):
            for key, value in node.items():
                visit(f"{prefix}{key}.", value)
            return
        key = prefix[:-1]
        flat[key] = node if isinstance(node, bool | int | float | str) else str(node)

    container = config_container(cfg)
    for key in (*RESUME_FREE_KEYS, "hydra", "device", "torch_threads"):
        container.pop(key, None)
    visit("", container)
    return flat


RUN_CLAIM = "run.claim"


def claim_run_dir(run_dir: Path) -> None:
    """Mark ``run_dir`` as this fresh run's own (an exclusive create), so that a second fresh
    run started in the same folder (two launches within the same clock tick, or a reused
    folder) fails at once instead of overwriting the first run's checkpoints and logs."""
    try:
        with open(run_dir / RUN_CLAIM, "x") as claim:
            claim.write(f"pid {os.getpid()} host {socket.gethostname()}\n")
    except FileExistsError:
        raise ConfigError(
            f"{run_dir} already holds a run ({RUN_CLAIM} exists): start the new run in "
            f"another folder, or continue that one with smarl-run resume={run_dir}"
        ) from None


def claim_is_stale(run_dir: Path) -> bool:
    """Whether ``run_dir``'s claim was left by a process of this host that has exited (a run
    killed before its first checkpoint). A claim of another host, or one without its host
    (older runs), is never judged stale: its process cannot be looked up from here."""
    pid = _claim_pid(run_dir)
    return pid is not None and not _alive(pid)


def claim_holder(run_dir: Path) -> int | None:
    """The pid of a live process of this host that holds ``run_dir``'s claim (it is training
    there now), else None."""
    pid = _claim_pid(run_dir)
    return pid if pid is not None and _alive(pid) else None


def take_over_claim(run_dir: Path) -> None:
    """Make ``run_dir``'s claim this resuming process's own, unless a live process of this
    host holds it: two processes training in one folder would interleave its checkpoints and
    logs (a resume started while the killed-looking run still trains)."""
    pid = claim_holder(run_dir)
    if pid is not None and pid != os.getpid():
        raise ConfigError(
            f"{run_dir} is being trained now by process {pid} ({RUN_CLAIM}): wait for it to "
            "end, or stop it, before resuming"
        )
    (run_dir / RUN_CLAIM).write_text(f"pid {os.getpid()} host {socket.gethostname()}\n")


def _claim_pid(run_dir: Path) -> int | None:
    """The pid in ``run_dir``'s claim if the claim is this host's, else None."""
    try:
        fields = (run_dir / RUN_CLAIM).read_text().split()
    except FileNotFoundError:
        return None
    if len(fields) != 4 or fields[0] != "pid" or fields[2] != "host":
        return None
    return int(fields[1]) if fields[3] == socket.gethostname() else None


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # alive, under another user
        return True
    return True


class Runner:
    """Trains one algorithm on one env as configured by ``cfg``, writing into ``run_dir``.

    ``resume=True`` continues from the newest checkpoint in ``run_dir`` that verifies (or
    starts from the beginning if there is none), appending to the run's TensorBoard logs.
    """

    def __init__(self, cfg: DictConfig, run_dir: str | Path, resume: bool = False) -> None:
        validate(cfg)
        self.cfg = cfg
        self.run_dir = Path(run_dir)
        self.run_dir.mkdir(parents=True, exist_ok=True)
        if resume:
            take_over_claim(self.run_dir)
        else:
            claim_run_dir(self.run_dir)
        if cfg.torch_threads > 0:
            torch.set_num_threads(int(cfg.torch_threads))
        seed_everything(int(cfg.seed))
        self.env = make_env(cfg, int(cfg.num_envs))
        self.eval_env = make_env(cfg, int(cfg.eval_episodes))
        self.spec = self.env.spec
        self.names = list(self.spec.names)
        if cfg.improve is not None:  # checked before training, not after it
            from smarl.improve import check_improvable

            check_improvable(OmegaConf.to_container(cfg.improve), self.env)
        self.algo = make_algo(cfg, self.env)
        buffer_rng = torch.Generator(device=self.env.device)
        buffer_rng.manual_seed(int(cfg.seed) + 1)
        n_step = int(cfg.n_step)
        self.buffer = ReplayBuffer(
            self.spec, int(cfg.buffer_size), cfg.device, buffer_rng, store_discount=n_step > 1
        )
        # n-step rows (smarl.nstep); None = each step goes to the buffer as it is
        self.nstep = NStepWindow(n_step, float(cfg.algo.gamma)) if n_step > 1 else None
        self.warmup_rng = torch.Generator(device=self.env.device)
        self.warmup_rng.manual_seed(int(cfg.seed) + 2)
        self.env_steps = 0
        self.updates = 0
        self.episodes = EpisodeTracker(self.env.num_envs, self.spec.n_roles, self.env.device)
        self.metrics = MetricAccumulator()
        # Loop position: what is due next, and what the last log window measured.
        self.obs: list[Tensor] | None = None  # the rollout's current observation per role
        self.next_log = int(cfg.log_interval)
        self.next_eval = int(cfg.eval_interval) if cfg.eval_interval > 0 else None
        self.next_ckpt = int(cfg.checkpoint_interval) if cfg.checkpoint_interval > 0 else None
        self.last_log_step = 0
        self.last_window: dict[str, list[float | None]] = {}  # metric means of the last window
        self.final_eval: dict[str, Any] | None = None
        self.elapsed_s = 0.0  # training wall time of earlier segments (resumed runs)
        self.update_s = 0.0
        self.eval_seed = int(cfg.seed) + EVAL_SEED_OFFSET
        self.resume = resume
        self.resumed_from: Path | None = None
        if resume:
            found = load_latest(self.run_dir / CHECKPOINT_DIR)
            if found is None:
                print(f"smarl: no checkpoint in {self.run_dir}, starting over", file=sys.stderr)
            else:
                self.load_state_dict(found[1], where=found[0])
                self.resumed_from = found[0]

    # ------------------------------------------------------------------ state
    def state_dict(self) -> dict[str, Any]:
        """Everything the rest of the run depends on (taken at the end of an iteration)."""
        return _compact(
            {
                "version": STATE_VERSION,
                "config": config_container(self.cfg),
                "algo": self.algo.state_dict(),
                "buffer": self.buffer.state_dict(),
                "nstep": None if self.nstep is None else self.nstep.state_dict(),
                "env": self.env.state_dict(),
                "eval_env": self.eval_env.state_dict(),
                "warmup_rng": self.warmup_rng.get_state(),
                "global_rng": capture_rng(),
                "obs": None if self.obs is None else [o.clone() for o in self.obs],
                "episodes": self.episodes.state_dict(),
                "metrics": self.metrics.state_dict(),
                "loop": {
                    "env_steps": self.env_steps,
                    "updates": self.updates,
                    "next_log": self.next_log,
                    "next_eval": self.next_eval,
                    "next_ckpt": self.next_ckpt,
                    "last_log_step": self.last_log_step,
                    "last_window": self.last_window,
                    "final_eval": self.final_eval,
                    "elapsed_s": self.elapsed_s,
                    "update_s": self.update_s,
                },
            }
        )

    def load_state_dict(self, state: dict[str, Any], where: Path | None = None) -> None:
        if state.get("version") != STATE_VERSION:
            raise ConfigError(f"checkpoint {where}: runner state version {state.get('version')}")
        check_same_run(state["config"], config_container(self.cfg), where or self.run_dir)
        self.algo.load_state_dict(state["algo"])
        self.buffer.load_state_dict(state["buffer"])
        device = self.env.device
        if self.nstep is not None:
            self.nstep.load_state_dict(state["nstep"], device)
        self.env.load_state_dict(state["env"])
        self.eval_env.load_state_dict(state["eval_env"])
        self.warmup_rng.set_state(state["warmup_rng"])
        self.obs = None if state["obs"] is None else [o.to(device) for o in state["obs"]]
        self.episodes.load_state_dict(state["episodes"])
        self.metrics.load_state_dict(state["metrics"], device)
        loop = state["loop"]
        self.env_steps, self.updates = int(loop["env_steps"]), int(loop["updates"])
        self.next_log, self.next_eval = loop["next_log"], loop["next_eval"]
        self.next_ckpt, self.last_log_step = loop["next_ckpt"], loop["last_log_step"]
        self.last_window, self.final_eval = loop["last_window"], loop["final_eval"]
        self.elapsed_s, self.update_s = float(loop["elapsed_s"]), float(loop["update_s"])
        restore_rng(state["global_rng"])  # last: nothing after it may draw from them

    def save_checkpoint(self, writer: SummaryWriter | None = None) -> Path:
        """Write ``checkpoints/step_<n>.pt`` (+ sidecar) and keep the last ``keep_checkpoints``.

        The TensorBoard writer is flushed first, so every event up to this step is on disk
        before the checkpoint a resumed run would continue from.
        """
        if writer is not None:
            writer.flush()
        return save_checkpoint(
            self.run_dir / CHECKPOINT_DIR,
            self.state_dict(),
            self.env_steps,
            int(self.cfg.keep_checkpoints),
        )

    # ------------------------------------------------------------------ logging helpers
    def log_per_role(self, writer: SummaryWriter, tag: str, values: Any) -> None:
        values = torch.as_tensor(values, dtype=torch.float32).flatten()
        if values.numel() == 1:
            writer.add_scalar(tag, float(values), self.env_steps)
            return
        for name, value in zip(self.names, values.tolist(), strict=True):
            if not math.isnan(value):
                writer.add_scalar(f"{tag}/{name}", value, self.env_steps)

    def log_eval(self, writer: SummaryWriter, result: dict[str, Any]) -> None:
        """An evaluation's return per role, mean episode length and the env's own figures
        (``evaluation_info``, e.g. the highway's crash_rate and mean_forward_speed) in
        TensorBoard: where rewards are <= 0 a return can rise because episodes got shorter."""
        self.log_per_role(writer, "eval/return", result["return_mean"])
        writer.add_scalar("eval/episode_length", result["episode_length_mean"], self.env_steps)
        for key, value in result.get("info", {}).items():
            if isinstance(value, int | float) and not isinstance(value, bool) and key != "episodes":
                writer.add_scalar(f"eval/{key}", float(value), self.env_steps)

    def write_log(self, writer: SummaryWriter) -> str | None:
        """Training returns and the means of the diagnostics since the last write."""
        recent = self.episodes.recent_mean()
        if recent is not None:
            self.log_per_role(writer, "train/return", recent)
        window = {}
        for key, value in self.metrics.pop_means():
            self.log_per_role(writer, f"train/{key}", value)
            window[key] = [_json_number(float(v)) for v in value.flatten().tolist()]
        if window:
            self.last_window = window
        self.last_log_step = self.env_steps
        if recent is None:
            return None
        pairs = zip(self.names, recent.tolist(), strict=True)
        return " ".join(f"{n}={v:.3g}" for n, v in pairs)

    def log_hparams(self, writer: SummaryWriter, final: dict[str, Any]) -> None:
        """The run's settings and final eval returns for TensorBoard's HParams view."""
        returns = final["return_mean"]
        metrics = {f"hparams/final_return/{n}": r for n, r in zip(self.names, returns, strict=True)}
        metrics["hparams/final_return_mean"] = sum(returns) / len(returns)
        folder = self.run_dir / "tb" / "hparams"
        shutil.rmtree(folder, ignore_errors=True)  # one session per run, also when resumed
        writer.add_hparams(
            hyperparameters(self.cfg), metrics, run_name="hparams", global_step=self.env_steps
        )

    def random_actions(self) -> list[Tensor]:
        return [
            torch.rand(self.env.num_envs, d, generator=self.warmup_rng, device=self.env.device)
            * 2.0
            - 1.0
            for d in self.spec.act_dims
        ]

    # ------------------------------------------------------------------ the loop
    def store(self, obs: list[Tensor], actions: list[Tensor], step: Step) -> None:
        """Put the step into the replay buffer, directly or as n-step rows (smarl.nstep)."""
        if self.nstep is None:
            self.buffer.add(
                obs, actions, step.reward, step.next_obs, step.terminated, step.next_role
            )
            return
        record = StepRecord(  # copies: the window keeps them for n steps
            obs=[o.clone() for o in obs],
            act=[a.clone() for a in actions],
            reward=step.reward.clone(),
            next_obs=[o.clone() for o in step.next_obs],
            terminated=step.terminated_per_role().clone(),
            ended=step.done.clone(),
            next_role=None if step.next_role is None else step.next_role.clone(),
        )
        row = self.nstep.push(record)
        if row is not None:
            self.buffer.add(
                row.obs, row.act, row.reward, row.next_obs, row.done, row.next_role, row.discount
            )

    def collect(self) -> None:
        """One rollout step of every env copy, stored in the replay buffer."""
        cfg = self.cfg
        obs = self.obs
        self.algo.set_progress(self.env_steps)
        self.algo.observe(obs)
        if self.env_steps < cfg.warmup_steps and cfg.warmup_actions == "uniform":
            actions = self.random_actions()
        else:
            actions = self.algo.act(obs, explore=True)
        step = self.env.step(actions)
        self.store(obs, actions, step)
        ended = self.episodes.add(step.reward, step.done)
        if ended is not None and self.env_steps >= cfg.warmup_steps:
            # only episodes that end once learning has begun: warm-up returns say nothing of
            # the algorithm's choices (a feedback schedule would random-walk on them)
            self.algo.observe_episodes(ended)
        self.obs = step.obs
        self.env_steps += self.env.num_envs

    def learn(self) -> None:
        """The updates due at ``updates_per_step`` after warm-up (fractions carry over)."""
        cfg = self.cfg
        if self.env_steps < cfg.warmup_steps or len(self.buffer) < cfg.batch_size:
            return
        learn_steps = self.env_steps - max(int(cfg.warmup_steps), 0)
        due = int(learn_steps * cfg.updates_per_step) - self.updates
        t0 = time.perf_counter()
        for _ in range(due):
            self.metrics.add(self.algo.update(self.buffer.sample(int(cfg.batch_size))))
            self.updates += 1
        self.update_s += time.perf_counter() - t0

    def periodic(self, writer: SummaryWriter, rate: RateMeter, bar: tqdm) -> None:
        """Whatever is due at this step: the log window, an evaluation, a checkpoint. (The
        final evaluation and checkpoint are :meth:`finish`'s.)"""
        cfg, total = self.cfg, int(self.cfg.total_steps)
        if self.env_steps >= self.next_log:
            steps_per_s, updates_per_s = rate.tick(self.env_steps, self.updates)
            writer.add_scalar("perf/env_steps_per_s", steps_per_s, self.env_steps)
            writer.add_scalar("perf/updates_per_s", updates_per_s, self.env_steps)
            postfix = self.write_log(writer)
            if postfix is not None:
                bar.set_postfix_str(postfix)
            self.next_log += int(cfg.log_interval)
        if self.next_eval is not None and self.next_eval <= self.env_steps < total:
            self.log_eval(writer, evaluate(self.algo, self.eval_env, self.eval_seed))
            self.next_eval += int(cfg.eval_interval)
        if self.next_ckpt is not None and self.next_ckpt <= self.env_steps < total:
            self.next_ckpt += int(cfg.checkpoint_interval)
            self.save_checkpoint(writer)

    def finish(self, writer: SummaryWriter, segment_start: float) -> dict[str, Any]:
        """Final evaluation and checkpoint (unless a resumed final checkpoint has them), the
        HParams summary; returns the evaluation."""
        if self.final_eval is None:
            if self.env_steps > self.last_log_step or self.metrics.values:
                self.write_log(writer)  # the last, partial window
            self.final_eval = evaluate(self.algo, self.eval_env, self.eval_seed)
            self.log_eval(writer, self.final_eval)
            self.elapsed_s += time.perf_counter() - segment_start
            self.save_checkpoint(writer)
        else:
            self.elapsed_s += time.perf_counter() - segment_start
        self.log_hparams(writer, self.final_eval)
        writer.close()
        return self.final_eval

    def train(self) -> dict[str, Any]:
        """Collect, learn and do what is due until ``total_steps``; then finish and write
        ``summary.json``."""
        cfg = self.cfg
        total = int(cfg.total_steps)
        show_progress = sys.stderr.isatty() if cfg.progress is None else bool(cfg.progress)
        # A resumed run drops the events a killed process wrote after its checkpoint.
        purge_step = self.env_steps + 1 if self.resume else None
        writer = SummaryWriter(log_dir=str(self.run_dir / "tb"), purge_step=purge_step)
        rate = RateMeter(self.env_steps, self.updates)
        started_unix = time.time()
        if self.obs is None:
            self.obs = self.env.reset(seed=int(cfg.seed))
        start = time.perf_counter()
        bar = tqdm(
            total=total,
            initial=self.env_steps,
            disable=not show_progress,
            unit="step",
            dynamic_ncols=True,
        )
        while self.env_steps < total:
            before = self.env_steps
            self.collect()
            bar.update(self.env_steps - before)
            self.learn()
            self.periodic(writer, rate, bar)
        bar.close()
        final = self.finish(writer, start)
        summary = self.summary(final, started_unix)
        (self.run_dir / "summary.json").write_text(json.dumps(summary, indent=2))
        return summary

    def summary(self, final: dict[str, Any], started_unix: float) -> dict[str, Any]:
        """``summary.json``: what ran, how fast, the last losses and the final evaluation."""
        cfg = self.cfg
        wall = max(self.elapsed_s, 1e-9)
        return {
            "algo": cfg.algo.name,
            "env": cfg.env.name,
            "seed": int(cfg.seed),
            "roles": self.names,
            "levels": list(self.spec.levels),
            "env_steps": self.env_steps,
            "updates": self.updates,
            "episodes": self.episodes.episodes,
            "wall_s": round(wall, 3),
            "env_steps_per_s": round(self.env_steps / wall, 2),
            "updates_per_s": round(self.updates / wall, 2),
            "update_s": round(self.update_s, 3),
            "losses": {k: v for k, v in self.last_window.items() if "loss" in k},
            "eval": final,
            "process": {
                "pid": os.getpid(),
                "started_unix": round(started_unix, 3),
                "finished_unix": round(time.time(), 3),
                "resumed_from": None if self.resumed_from is None else str(self.resumed_from),
            },
        }


def train(cfg: DictConfig, run_dir: str | Path, resume: bool = False) -> dict[str, Any]:
    """Train as configured, writing everything into ``run_dir``; returns the summary.

    ``resume=True`` continues the run already in ``run_dir`` from its newest valid checkpoint.
    With ``improve`` set (``improve=rollout``), the trained actors are then improved by
    :func:`smarl.improve.improve` into ``<run_dir>/<improve.out>/`` (resumed there if it was
    cut off), and its summary joins ``summary.json`` as ``improved``.
    """
    summary = Runner(cfg, run_dir, resume=resume).train()
    if cfg.improve is not None:
        from smarl.improve import improve, improve_config

        settings = improve_config(OmegaConf.to_container(cfg.improve))
        summary["improved"] = improve(run_dir, settings, log=lambda line: print(line, flush=True))
        (Path(run_dir) / "summary.json").write_text(json.dumps(summary, indent=2))
    return summary
