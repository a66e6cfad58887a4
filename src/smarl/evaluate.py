"""``smarl-eval``: evaluate saved policies, optionally as an animated GIF.

    smarl-eval outputs/runs/<run>                         # newest valid checkpoint of a run
    smarl-eval outputs/runs/<run>/checkpoints/step_000000020000.pt episodes=64
    smarl-eval outputs/runs/<run> gif=episode.gif fps=10   # particle envs and highway render
    smarl-eval outputs/runs/<run> gif=episode.gif scale=3  # frames enlarged 3x
    smarl-eval outputs/runs/<run> env.obstacle_offset=0.625  # an env setting changed
    smarl-eval outputs/runs/<run>/improve gif=passing.gif  # smarl-improve's learners drive

It rebuilds the env and the algorithm from the config saved inside the checkpoint, loads the
policies (and whatever else the algorithm's state holds, e.g. observation statistics), and runs
``episodes`` deterministic (greedy, noise-free) episodes, one per env copy, with the same code
as the runner's evaluation (:func:`smarl.runner.evaluate`). The default seed is the run's own
evaluation seed, so ``episodes=<eval_episodes>`` on a finished run reproduces its
``summary.json`` evaluation exactly. It prints the return per agent (mean ± std over episodes)
and the env's evaluation info. ``gif=`` writes episode 0 (copy 0) with Pillow, each frame
enlarged by ``scale`` (nearest neighbour, so lines stay sharp; by default the smallest factor
that makes a frame at least :data:`GIF_MIN_HEIGHT` pixels high, at most 8 and within
:data:`GIF_MAX_WIDTH`). ``env.KEY=VALUE`` arguments change the saved env settings for this
evaluation (a policy trained on highway_easy driven with hard's offsets, or another render
view); a change of what the policies observe fails when the policies are loaded.

A folder that ``smarl-improve`` wrote (``<run>/<out>``) is driven by its learners over the
run's greedy actors (:func:`smarl.improve.load_improved`), on the same seeds as the run's own
evaluation, so ``smarl-eval <run>`` and ``smarl-eval <run>/<out>`` compare the two policies
episode for episode.
"""

from __future__ import annotations

import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import torch
from omegaconf import DictConfig, OmegaConf

from smarl.checkpoint import (
    CHECKPOINT_DIR,
    CheckpointError,
    load_checkpoint,
    load_latest,
)
from smarl.config import ConfigError, typed_config
from smarl.registry import UnknownNameError

USAGE = (
    "usage: smarl-eval <run folder or checkpoint> [episodes=N] [gif=PATH] [fps=F] [scale=K] "
    "[seed=S] [env.KEY=VALUE ...]"
)
OPTIONS = {"episodes": int, "gif": str, "fps": float, "scale": int, "seed": int, "device": str}
GIF_MIN_HEIGHT = 240  # pixels: the default scale enlarges smaller frames...
GIF_MAX_WIDTH = 1200  # ...unless that makes them wider than this (the highway's wide frames)


def find_checkpoint(path: str | Path) -> tuple[Path, dict[str, Any]]:
    """A run folder's newest valid checkpoint, or the checkpoint file ``path`` itself."""
    path = Path(path)
    if path.is_dir():
        folder = path / CHECKPOINT_DIR if (path / CHECKPOINT_DIR).is_dir() else path
        found = load_latest(folder)
        if found is None:
            raise CheckpointError(f"no checkpoint in {folder}")
        return found
    return path, load_checkpoint(path)


def gif_scale(frame_height: int, frame_width: int = 0) -> int:
    """The default enlargement: the smallest integer factor reaching GIF_MIN_HEIGHT, at most 8
    and at most what keeps the frame within GIF_MAX_WIDTH (never below 1)."""
    factor = min(8, -(-GIF_MIN_HEIGHT // max(frame_height, 1)))
    if frame_width > 0:
        factor = min(factor, GIF_MAX_WIDTH // frame_width)
    return max(1, factor)


def write_gif(
    frames: Sequence[np.ndarray], path: str | Path, fps: float, scale: int | None = None
) -> None:
    """An animated GIF (looping) of RGB ``[H, W, 3]`` uint8 frames, enlarged ``scale`` times
    (None: :func:`gif_scale`)."""
    from PIL import Image

    scale = gif_scale(*frames[0].shape[:2]) if scale is None else int(scale)
    images = [Image.fromarray(np.asarray(frame, dtype=np.uint8)) for frame in frames]
    if scale > 1:
        images = [im.resize((im.width * scale, im.height * scale), Image.NEAREST) for im in images]
    images[0].save(
        path,
        save_all=True,
        append_images=images[1:],
        duration=max(int(round(1000.0 / fps)), 20),
        loop=0,
    )


def evaluate_checkpoint(
    path: str | Path,
    episodes: int | None = None,
    gif: str | Path | None = None,
    fps: float = 10.0,
    seed: int | None = None,
    device: str | None = None,
    scale: int | None = None,
    env_overrides: Sequence[str] = (),
) -> dict[str, Any]:
    """Evaluate the policies in ``path`` (a run folder or a checkpoint); see the module doc.
    ``env_overrides``: ``env.KEY=VALUE`` strings applied to the saved config.

    Returns the runner's evaluation result plus ``checkpoint``, ``env_steps``, ``episodes``,
    ``seed``, ``roles`` and, with ``gif``, ``gif_frames``.
    """
    from smarl.improve import is_improved
    from smarl.runner import EVAL_SEED_OFFSET, evaluate, make_algo, make_env

    improved = is_improved(path)
    checkpoint, state = find_checkpoint(Path(path).parent if improved else path)
    cfg = typed_config(with_env_overrides(state["config"], env_overrides))
    if device is not None:
        if improved and device != "cpu":
            raise ConfigError("smarl-improve's learners run on the CPU: drop device=")
        cfg.device = device
    episodes = int(cfg.eval_episodes) if episodes is None else int(episodes)
    if episodes < 1:
        raise ConfigError(f"episodes must be >= 1, got {episodes}")
    if fps <= 0:
        raise ConfigError(f"fps must be > 0, got {fps}")
    if scale is not None and scale < 1:
        raise ConfigError(f"scale must be >= 1, got {scale}")
    if cfg.torch_threads > 0:
        torch.set_num_threads(int(cfg.torch_threads))
    seed = int(cfg.seed) + EVAL_SEED_OFFSET if seed is None else int(seed)
    frames: list[np.ndarray] | None = None if gif is None else []
    if improved:
        result = _evaluate_improved(path, episodes, seed, frames, env_overrides)
    else:
        env = make_env(cfg, episodes)
        _require_render(env, cfg, frames)
        algo = make_algo(cfg, env)
        load_policies(algo, state["algo"], env_overrides)
        result = evaluate(algo, env, seed, frames=frames)
        result["roles"] = list(env.spec.names)
    if gif is not None and frames:
        write_gif(frames, gif, fps, scale)
    result.update(
        checkpoint=str(checkpoint),
        env_steps=int(state["loop"]["env_steps"]),
        episodes=episodes,
        seed=seed,
        algo=str(cfg.algo.name),
        env=str(cfg.env.name),
    )
    if frames is not None:
        result["gif_frames"] = len(frames)
    return result


def _require_render(env: Any, cfg: Any, frames: list[np.ndarray] | None) -> None:
    """gif= on an env that cannot render fails before any episode runs."""
    if frames is None:
        return
    try:
        env.render(0)
    except NotImplementedError:
        raise ConfigError(
            f"env {cfg.env.name!r} does not render, so gif= is not available for it"
        ) from None


def load_policies(algo: Any, state: dict[str, Any], env_overrides: Sequence[str] = ()) -> None:
    """``algo.load_state_dict(state)``; a size mismatch (what the policies observe changed,
    e.g. by an ``env.`` override) fails in one line."""
    try:
        algo.load_state_dict(state)
    except RuntimeError as err:  # torch's size mismatch
        changed = f" with {' '.join(env_overrides)}" if env_overrides else ""
        detail = str(err).splitlines()[1].strip() if "\n" in str(err) else str(err)
        raise ConfigError(f"the saved policies do not fit the env{changed}: {detail}") from None


def _evaluate_improved(
    folder: str | Path,
    episodes: int,
    seed: int,
    frames: list[np.ndarray] | None,
    env_overrides: Sequence[str],
) -> dict[str, Any]:
    """One episode per copy of ``smarl-improve``'s policy in ``folder`` (its learners over the
    run's greedy actors, :func:`smarl.improve.load_improved`), as the runner's evaluation
    reports it."""
    from smarl.improve import load_improved, run_episode

    run_cfg, env, policy, _ = load_improved(folder, episodes, env_overrides)
    _require_render(env, run_cfg, frames)
    episode = run_episode(env, policy, seed, frames=frames)
    return {
        "return_mean": episode.returns,
        "return_std": episode.return_std,
        "episode_length_mean": episode.length,
        "info": episode.info,
        "roles": list(env.spec.names),
        "improved": f"{folder} ({len(policy.steps)} steps of smarl-improve)",
    }


def with_env_overrides(saved: dict[str, Any], overrides: Sequence[str]) -> DictConfig:
    """The saved config with ``env.KEY=VALUE`` overrides merged in (validated by typing)."""
    config = OmegaConf.create(saved)
    for override in overrides:
        key, sep, _ = override.partition("=")
        if not sep or not key.startswith("env.") or OmegaConf.select(config, key) is None:
            raise ConfigError(f"{override!r}: not an env setting of this run (env.KEY=VALUE)")
        config = OmegaConf.merge(config, OmegaConf.from_dotlist([override]))
    return config


def parse_args(argv: Sequence[str]) -> tuple[str, dict[str, Any]]:
    """``<path> key=value ...`` -> the path and the typed options; bad input exits in one line."""
    if not argv or argv[0] in ("-h", "--help"):
        print(USAGE)
        sys.exit(0 if argv else 2)
    path, options = argv[0], {}
    for arg in argv[1:]:
        key, sep, value = arg.partition("=")
        if sep and key.startswith("env."):
            options.setdefault("env_overrides", []).append(arg)
            continue
        if not sep or key not in OPTIONS:
            sys.exit(f"smarl-eval: error: unknown argument {arg!r}; {USAGE}")
        try:
            options[key] = OPTIONS[key](value)
        except ValueError:
            sys.exit(f"smarl-eval: error: {key}={value!r} is not a valid {OPTIONS[key].__name__}")
    return path, options


def main(argv: Sequence[str] | None = None) -> None:
    path, options = parse_args(list(sys.argv[1:] if argv is None else argv))
    try:
        result = evaluate_checkpoint(path, **options)
    except (CheckpointError, ConfigError, UnknownNameError) as err:
        print(f"smarl-eval: error: {err}", file=sys.stderr)
        sys.exit(2)
    print(
        f"[{result['algo']} on {result['env']}] {result['checkpoint']} "
        f"(env step {result['env_steps']}): {result['episodes']} deterministic episodes, "
        f"seed {result['seed']}"
    )
    if "improved" in result:
        print(f"  driven by the learners of {result['improved']}")
    pairs = zip(result["return_mean"], result["return_std"], strict=True)
    for name, (mean, std) in zip(result["roles"], pairs, strict=True):
        print(f"  return {name}: {mean:.6g} ± {std:.3g}")
    print(f"  episode length: {result['episode_length_mean']:.4g} steps (mean)")
    for key, value in result["info"].items():
        print(f"  {key}: {value}")
    if "gif_frames" in result:
        print(f"  gif: {options['gif']} ({result['gif_frames']} frames)")


if __name__ == "__main__":
    main()
