"""``smarl-run``: the Hydra application.

    smarl-run algo=smarl env=market schedule=linear
    smarl-run -m seed=0,1,2 schedule.alpha=0,0.5,1      # a multirun sweep, one folder per job
    smarl-run resume=outputs/runs/<run>                  # continue a killed run in its folder

Configuration ships inside the package, ``smarl/conf/`` (Hydra's ``pkg://smarl.conf``; the
repository's ``conf`` links to it), so an installed wheel runs from any folder. Groups ``algo``,
``env``, ``schedule``, ``improve``; the root schema is :class:`smarl.config.Config`. Errors in
the configuration are reported in one line.
"""

from __future__ import annotations

import sys
from importlib.resources import files
from pathlib import Path

import hydra
from hydra import compose as hydra_compose
from hydra import initialize_config_module
from hydra.core.hydra_config import HydraConfig
from hydra.types import RunMode
from omegaconf import DictConfig

from smarl.checkpoint import CHECKPOINT_DIR, list_checkpoints
from smarl.config import RESUME_FREE_KEYS, ConfigError, register_schemas
from smarl.registry import UnknownNameError

CONF_MODULE = "smarl.conf"
CONF_DIR = Path(str(files(CONF_MODULE)))  # the same folder on disk, for tools that list it

register_schemas()


def compose(overrides: list[str] | None = None) -> DictConfig:
    """The composed config for ``overrides``, as ``smarl-run`` would see it (for scripts/tests)."""
    with initialize_config_module(config_module=CONF_MODULE, version_base="1.3"):
        return hydra_compose(config_name="config", overrides=list(overrides or []))


def run(cfg: DictConfig, run_dir: str | Path, resume: bool = False) -> dict:
    """Train (or continue, ``resume``) and print the headline result; bad settings or an
    unusable checkpoint exit with one line on stderr."""
    from smarl.checkpoint import CheckpointError
    from smarl.runner import train

    try:
        summary = train(cfg, run_dir, resume=resume)
    except (ConfigError, UnknownNameError, CheckpointError) as err:
        print(f"smarl-run: error: {err}", file=sys.stderr)
        sys.exit(2)
    returns = ", ".join(
        f"{name}={value:.4g}"
        for name, value in zip(summary["roles"], summary["eval"]["return_mean"], strict=True)
    )
    print(f"[{summary['algo']} on {summary['env']}, seed {summary['seed']}] eval return: {returns}")
    for key, value in summary["eval"]["info"].items():
        print(f"  {key}: {value}")
    if "improved" in summary:  # improve=rollout: what the improved learners drive
        improved = summary["improved"]["improved"]
        pairs = zip(summary["roles"], improved["returns"], strict=True)
        print(f"  improved ({cfg.improve.out}/): {', '.join(f'{n}={v:.4g}' for n, v in pairs)}")
    print(f"  run folder: {run_dir}")
    return summary


@hydra.main(version_base="1.3", config_path=f"pkg://{CONF_MODULE}", config_name="config")
def _app(cfg: DictConfig) -> float:
    hydra_cfg = HydraConfig.get()
    if cfg.resume is not None:  # main() pointed Hydra at the run folder and left .hydra/ alone
        summary = resume_run(Path(cfg.resume), progress=cfg.progress)
    elif hydra_cfg.mode == RunMode.MULTIRUN:
        # A sweep job whose folder already holds checkpoints (the same sweep command run again
        # with the same hydra.sweep.dir) continues from them: a finished job only re-reports,
        # a killed one resumes, so a cut-off sweep goes on where it stopped. One killed before
        # its first checkpoint (its claim left by an exited process) starts over in its folder.
        from smarl.runner import claim_is_stale

        job_dir = Path(hydra_cfg.runtime.output_dir)
        resume = bool(list_checkpoints(job_dir / CHECKPOINT_DIR)) or claim_is_stale(job_dir)
        summary = run(cfg, job_dir, resume=resume)
    else:
        summary = run(cfg, hydra_cfg.runtime.output_dir)
    return sweep_objective(summary)


def sweep_objective(summary: dict) -> float:
    """What sweepers (e.g. Optuna) optimise: the mean over roles of the final greedy eval
    return (with ``improve=``, the improved learners')."""
    if "improved" in summary:
        returns = summary["improved"]["improved"]["returns"]
    else:
        returns = summary["eval"]["return_mean"]
    return float(sum(returns) / len(returns))


def resume_run(run_dir: Path, progress: bool | None = None) -> dict:
    """Continue the run in ``run_dir`` with the config saved there (``.hydra/config.yaml``)."""
    from smarl.config import load_run_config

    try:
        cfg = load_run_config(run_dir)
    except ConfigError as err:
        print(f"smarl-run: error: {err}", file=sys.stderr)
        sys.exit(2)
    cfg.progress = progress
    return run(cfg, run_dir, resume=True)


# Overrides that may accompany resume=: they change nothing the run computes.
RESUME_ALLOWED_PREFIXES = (*(f"{key}=" for key in RESUME_FREE_KEYS), "hydra.", "hydra/")


def resume_argv(args: list[str]) -> list[str]:
    """Command-line arguments for ``resume=<run folder>``: the run continues in that folder.

    Hydra would otherwise open a new run folder and write the resuming command's config into
    it; pointing ``hydra.run.dir`` at the run folder and switching ``hydra.output_subdir`` off
    keeps the run's own folder and its saved ``.hydra/`` config (the one the run continues with).
    """
    folders = [arg.split("=", 1)[1] for arg in args if arg.startswith("resume=")]
    if not folders:
        return args
    if any(arg in ("-m", "--multirun") for arg in args):
        sys.exit("smarl-run: error: resume= continues one run; it cannot be used with -m")
    folder = Path(folders[-1])
    if not (folder / ".hydra" / "config.yaml").is_file():
        sys.exit(f"smarl-run: error: resume={folder}: not a run folder (no .hydra/config.yaml)")
    others = [arg for arg in args if not arg.startswith(RESUME_ALLOWED_PREFIXES)]
    if others:
        sys.exit(
            "smarl-run: error: resume= continues a run with its saved config; "
            f"drop: {' '.join(others)}"
        )
    quoted = "'" + str(folder.resolve()).replace("\\", "\\\\").replace("'", "\\'") + "'"
    kept = [arg for arg in args if not arg.startswith("resume=")]
    return [*kept, f"resume={quoted}", f"hydra.run.dir={quoted}", "hydra.output_subdir=null"]


def main() -> None:
    sys.argv[1:] = resume_argv(sys.argv[1:])
    _app()


if __name__ == "__main__":
    main()
