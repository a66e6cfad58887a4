"""``smarl-run``: the Hydra application.

    smarl-run algo=smarl env=market schedule=linear
    smarl-run -m seed=0,1,2 schedule.alpha=0,0.5,1      # a multirun sweep, one folder per job

Configuration lives in ``conf/`` (groups ``algo``, ``env``, ``schedule``); the root schema is
:class:`smarl.config.Config`. Errors in the configuration are reported in one line.
"""

from __future__ import annotations

import sys
from pathlib import Path

import hydra
from hydra import compose as hydra_compose
from hydra import initialize_config_dir
from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig

from smarl.config import ConfigError, register_root_schema
from smarl.registry import UnknownNameError, load_plugins

CONF_DIR = Path(__file__).resolve().parents[2] / "conf"

load_plugins()
register_root_schema()


def compose(overrides: list[str] | None = None) -> DictConfig:
    """The composed config for ``overrides``, as ``smarl-run`` would see it (for scripts/tests)."""
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        return hydra_compose(config_name="config", overrides=list(overrides or []))


def run(cfg: DictConfig, run_dir: str | Path) -> dict:
    """Train and print the headline result; bad settings exit with one line on stderr."""
    from smarl.runner import train

    try:
        summary = train(cfg, run_dir)
    except (ConfigError, UnknownNameError) as err:
        print(f"smarl-run: error: {err}", file=sys.stderr)
        sys.exit(2)
    returns = ", ".join(
        f"{name}={value:.4g}"
        for name, value in zip(summary["roles"], summary["eval"]["return_mean"], strict=True)
    )
    print(f"[{summary['algo']} on {summary['env']}, seed {summary['seed']}] eval return: {returns}")
    for key, value in summary["eval"]["info"].items():
        print(f"  {key}: {value}")
    print(f"  run folder: {run_dir}")
    return summary


@hydra.main(version_base="1.3", config_path=str(CONF_DIR), config_name="config")
def _app(cfg: DictConfig) -> float:
    summary = run(cfg, HydraConfig.get().runtime.output_dir)
    # The return value is what sweepers (e.g. Optuna) optimise: the mean final eval return.
    returns = summary["eval"]["return_mean"]
    return float(sum(returns) / len(returns))


def main() -> None:
    _app()


if __name__ == "__main__":
    main()
