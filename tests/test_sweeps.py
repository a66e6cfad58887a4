"""Sweeps beyond one process: the launcher/sweeper configs in conf/hydra compose with the
installed plugins; joblib runs jobs in parallel, submitit's local executor runs a job, Optuna
runs trials on the Hydra app's return value (the mean final eval return). The runs are slow
(each job is a fresh Python process importing torch), so they are marked ``slow``."""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
from pathlib import Path

import pytest
import yaml
from hydra import compose, initialize_config_dir

from smarl.cli import CONF_DIR

CLI = [sys.executable, "-m", "smarl.cli", "-m"]
TINY = [
    "num_envs=64",
    "warmup_steps=320",
    "batch_size=64",
    "updates_per_step=0.05",
    "eval_episodes=2",
    "progress=false",
]


def hydra_node(choice: str):
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        return compose(config_name="config", overrides=[choice], return_hydra_config=True).hydra


def sweep(folder: Path, *overrides: str, total_steps: int = 640) -> list[dict]:
    done = subprocess.run(
        [*CLI, *overrides, *TINY, f"total_steps={total_steps}", f"hydra.sweep.dir={folder}"],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert done.returncode == 0, done.stderr[-3000:]
    return [json.loads(p.read_text()) for p in sorted(folder.glob("*/summary.json"))]


@pytest.mark.parametrize(
    "choice, target, values",
    [
        ("hydra/launcher=parallel", "joblib_launcher.JoblibLauncher", {"n_jobs": 2}),
        ("hydra/launcher=slurm", "submitit_launcher.SlurmLauncher", {"cpus_per_task": 2}),
        ("hydra/launcher=local", "submitit_launcher.LocalLauncher", {"cpus_per_task": 1}),
    ],
)
def test_launcher_configs_compose(choice, target, values):
    launcher = hydra_node(choice).launcher
    assert launcher._target_.endswith(target)
    for key, value in values.items():
        assert launcher[key] == value


def test_optuna_config_maximises_over_alpha_and_learning_rates():
    sweeper = hydra_node("hydra/sweeper=tune").sweeper
    assert sweeper._target_.endswith("optuna_sweeper.OptunaSweeper")
    assert str(sweeper.direction) == "maximize" and sweeper.sampler.seed == 0
    assert set(sweeper.params) == {"schedule.alpha", "algo.actor_lr", "algo.critic_lr"}


@pytest.mark.slow
def test_joblib_runs_two_jobs_in_parallel(tmp_path):
    # Long enough (a few seconds of training each) that jitter in the workers' start-up
    # cannot separate two jobs that do run at the same time.
    runs = sweep(tmp_path, "hydra/launcher=parallel", "seed=0,1", total_steps=3200)
    assert len(runs) == 2
    pids = {run["process"]["pid"] for run in runs}
    assert len(pids) == 2 and os.getpid() not in pids
    starts = [run["process"]["started_unix"] for run in runs]
    ends = [run["process"]["finished_unix"] for run in runs]
    assert max(starts) < min(ends), "the two jobs' training intervals do not overlap"


@pytest.mark.slow
def test_submitit_local_executor_runs_a_job(tmp_path):
    (run,) = sweep(tmp_path, "hydra/launcher=local", "seed=3")
    assert run["seed"] == 3 and run["env_steps"] == 640
    assert run["process"]["pid"] != os.getpid()
    assert list((tmp_path / ".submitit").glob("*/*_result.pkl"))  # submitit's own job record


@pytest.mark.slow
def test_optuna_sweep_runs_three_trials(tmp_path):
    runs = sweep(tmp_path, "hydra/sweeper=tune", "hydra.sweeper.n_trials=3", "algo=smarl")
    assert len(runs) == 3
    results = yaml.safe_load((tmp_path / "optimization_results.yaml").read_text())
    assert set(results["best_params"]) == {"schedule.alpha", "algo.actor_lr", "algo.critic_lr"}
    assert 0.0 <= results["best_params"]["schedule.alpha"] <= 1.0
    objective = [sum(r["eval"]["return_mean"]) / len(r["eval"]["return_mean"]) for r in runs]
    assert math.isclose(results["best_value"], max(objective), rel_tol=1e-12)


def test_a_cut_off_sweep_continues_where_it_stopped(tmp_path):
    """The same sweep command with the same hydra.sweep.dir: finished jobs only re-report (from
    their final checkpoint), a job killed after a checkpoint resumes from it."""
    args = ("seed=0,1", "checkpoint_interval=320")
    first = sweep(tmp_path, *args)
    assert [run["process"]["resumed_from"] for run in first] == [None, None]
    # job 1 "killed" after its 320-step checkpoint: its final checkpoint and summary are gone
    job1 = sorted(p.parent for p in tmp_path.glob("*/summary.json"))[1]
    (job1 / "summary.json").unlink()
    for suffix in (".pt", ".json"):
        (job1 / "checkpoints" / f"step_{640:012d}{suffix}").unlink()
    again = sweep(tmp_path, *args)
    assert again[0]["process"]["resumed_from"].endswith(f"step_{640:012d}.pt")
    assert again[1]["process"]["resumed_from"].endswith(f"step_{320:012d}.pt")
    for before, after in zip(first, again, strict=True):  # exact resume: the same results
        assert after["eval"] == before["eval"] and after["env_steps"] == before["env_steps"]


def test_the_sweep_objective_is_the_mean_final_return_or_the_improved_one() -> None:
    """What Optuna optimises (the Hydra app's return value), from a run's summary: the mean over
    roles of the final greedy eval return; with improve=, the improved learners' mean."""
    from smarl.cli import sweep_objective

    summary = {"eval": {"return_mean": [-3.0, 1.0]}}
    assert sweep_objective(summary) == -1.0
    summary["improved"] = {
        "base": {"returns": [-3.0, 1.0], "info": {}},
        "improved": {"returns": [-0.5, 0.5], "info": {}},
    }
    assert sweep_objective(summary) == 0.0  # the improved learners', not the base run's -1
