"""scripts/thesis.py: a group's sweep runs, resumes (finished and recorded jobs are not run
again) and plots.

A market group at a few hundred steps stands in for the chapter-5 sweeps (same driver, same
launcher, same plot), one job at a time.
"""

from __future__ import annotations

import json
import os
import socket
import subprocess
import sys
from pathlib import Path

SCRIPT = Path(__file__).resolve().parents[1] / "scripts" / "thesis.py"
TINY = [
    "total_steps=512",
    "num_envs=64",
    "warmup_steps=256",
    "batch_size=64",
    "eval_interval=256",
    "checkpoint_interval=256",
    "eval_episodes=4",
    "progress=false",
]


def thesis(tmp_path: Path, *args: str) -> subprocess.CompletedProcess:
    cmd = [sys.executable, str(SCRIPT), "--runs", str(tmp_path / "runs")]
    cmd += ["--results", str(tmp_path / "results"), *args]
    if args[0] == "run":
        cmd.insert(cmd.index("run") + 1, "--jobs=1")
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, f"{done.stdout[-2000:]}\n{done.stderr[-3000:]}"
    return done


def test_a_group_runs_resumes_and_plots(tmp_path: Path) -> None:
    thesis(tmp_path, "run", "market", "maddpg", "--", *TINY)
    jobs = sorted((tmp_path / "runs" / "market" / "maddpg").glob("*seed=*"))
    assert len(jobs) == 3  # seeds 0, 1, 2
    first = [json.loads((job / "summary.json").read_text()) for job in jobs]
    assert [s["seed"] for s in first] == [0, 1, 2] and {s["env_steps"] for s in first} == {512}

    done = thesis(tmp_path, "run", "market", "maddpg", "--", *TINY)  # the same command again
    assert done.stdout.count(": finished") == 3 and "+ " not in done.stdout  # nothing launched
    again = [json.loads((job / "summary.json").read_text()) for job in jobs]
    assert again == first

    # a job killed after its first checkpoint (step 256 of 512) resumes from it, exactly
    (jobs[1] / "summary.json").unlink()
    for final in (jobs[1] / "checkpoints").glob(f"step_{512:012d}.*"):
        final.unlink()
    thesis(tmp_path, "run", "market", "maddpg", "--", *TINY)
    resumed = json.loads((jobs[1] / "summary.json").read_text())
    assert resumed["process"]["resumed_from"].endswith(f"step_{256:012d}.pt")
    assert resumed["eval"] == first[1]["eval"]

    thesis(tmp_path, "plot", "market")
    results = tmp_path / "results" / "market"
    assert (results / "maddpg" / "eval_return.png").is_file()
    curves = (results / "maddpg" / "curves_eval_return.csv").read_text().splitlines()
    assert len(curves) == 1 + 3 * 2 * 2  # header + 3 seeds x 2 roles x 2 evaluations
    table = (results / "compare" / "final_eval_return.csv").read_text()
    assert table.count("\n") == 3 and table.count(",3,0 1 2,") == 2  # a row per role, 3 seeds


def test_recorded_runs_are_not_run_again_and_are_plotted_without_their_folders(
    tmp_path: Path,
) -> None:
    """The committed results are the ledger of finished runs: on a new machine (run folders
    gone) the same command runs only the jobs not recorded, and plot draws both."""
    thesis(tmp_path, "run", "market", "maddpg", "--", *TINY, "seed=0,1")
    thesis(tmp_path, "plot", "market")
    results = tmp_path / "results" / "market" / "maddpg"
    recorded = (results / "curves_eval_return.csv").read_text()
    subprocess.run(["rm", "-r", str(tmp_path / "runs")], check=True)  # a new machine

    plan = thesis(tmp_path, "run", "--dry-run", "market", "maddpg", "--", *TINY)
    assert plan.stdout.count(": recorded in ") == 2 and plan.stdout.count("would run: 2_") == 1
    assert not (tmp_path / "runs").exists()  # a dry run launches nothing

    done = thesis(tmp_path, "run", "market", "maddpg", "--", *TINY)  # seeds 0, 1, 2
    assert done.stdout.count(": recorded in ") == 2
    jobs = sorted(p.name for p in (tmp_path / "runs" / "market" / "maddpg").glob("*seed=*"))
    assert len(jobs) == 1 and jobs[0].startswith("2_") and ",seed=2," in jobs[0]

    thesis(tmp_path, "plot", "market")
    curves = (results / "curves_eval_return.csv").read_text().splitlines()
    assert len(curves) == 1 + 3 * 2 * 2  # seeds 0 and 1 from the ledger, 2 from its folder
    assert set(recorded.splitlines()) < set(curves)
    table = (results / "final_eval_return.csv").read_text()
    assert table.count(",3,0 1 2,") == 2


def test_sweep_jobs_are_numbered_as_hydra_numbers_them() -> None:
    driver = load_driver()
    jobs = driver.sweep_jobs("market", "static", ["algo.model.actor_hidden=[8,8]"])
    assert len(jobs) == 15 and jobs[0][0] == 0 and jobs[-1][0] == 14
    number, overrides = jobs[4]  # alpha 0.25, seed 1: alpha outer, seeds fastest
    assert "schedule.alpha=0.25" in overrides and "seed=1" in overrides
    assert "algo.model.actor_hidden=[8,8]" in overrides  # a list value is one value
    name = driver.override_dirname([*overrides, "hydra.job.chdir=false"])
    assert name.startswith("algo.model.actor_hidden=[8,8],algo=smarl,") and "hydra" not in name
    assert driver.job_key(f"{number}_{name}") == name


def test_a_job_killed_before_its_first_checkpoint_starts_over(tmp_path: Path) -> None:
    """A job's folder with only the claim of an exited process (killed before it saved
    anything) does not stop the sweep: the job trains from the start in that folder."""
    thesis(tmp_path, "run", "market", "maddpg", "--", *TINY, "seed=0")
    (job,) = (tmp_path / "runs" / "market" / "maddpg").glob("*seed=0*")
    first = json.loads((job / "summary.json").read_text())
    for item in [job / "checkpoints", job / "summary.json"]:
        subprocess.run(["rm", "-r", str(item)], check=True)
    gone = subprocess.run(
        [sys.executable, "-c", "import os; print(os.getpid())"],
        capture_output=True,
        text=True,
        check=True,
    )
    host = subprocess.run(
        [sys.executable, "-c", "import socket; print(socket.gethostname())"],
        capture_output=True,
        text=True,
        check=True,
    )
    (job / "run.claim").write_text(f"pid {gone.stdout.strip()} host {host.stdout.strip()}\n")
    thesis(tmp_path, "run", "market", "maddpg", "--", *TINY, "seed=0")
    again = json.loads((job / "summary.json").read_text())
    assert again["eval"] == first["eval"] and again["process"]["resumed_from"] is None


def test_a_job_held_by_a_live_process_is_left_to_it(tmp_path: Path) -> None:
    thesis(tmp_path, "run", "market", "maddpg", "--", *TINY, "seed=0")
    (job,) = (tmp_path / "runs" / "market" / "maddpg").glob("*seed=0*")
    for item in [job / "checkpoints", job / "summary.json"]:  # as a job still training
        subprocess.run(["rm", "-r", str(item)], check=True)
    (job / "run.claim").write_text(f"pid {os.getpid()} host {socket.gethostname()}\n")
    cmd = [
        sys.executable,
        str(SCRIPT),
        "--runs",
        str(tmp_path / "runs"),
        "run",
        "--jobs=1",
        "market",
        "maddpg",
        "--",
        *TINY,
        "seed=0",
    ]
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr
    assert f"trained now by process {os.getpid()}" in done.stdout and "+ " not in done.stdout
    assert not (job / "checkpoints").exists()  # not launched


def load_driver():
    import importlib.util

    spec = importlib.util.spec_from_file_location("thesis_driver", SCRIPT)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_the_best_group_is_found_when_a_sweep_has_one_subgroup() -> None:
    """compare/ takes the best static and the best scheduled group among those with the most
    finished runs; a schedules sweep with only linear finished is one subgroup, labelled by the
    group's label key (it was silently empty)."""
    from smarl.plot import RunData

    driver = load_driver()

    def run(name: str, schedule: str, alpha: float) -> RunData:
        config = {"schedule.name": schedule, "schedule.alpha": alpha, "seed": 0}
        return RunData(Path(name), config, ["leader"], [0])

    linear = [run("a", "linear", 1.0), run("b", "linear", 1.0)]
    rows = [{"group": "schedule=linear", "level": 0, "final_mean": -1.0, "runs": 2}]
    keys = driver.LABEL_KEYS["schedules"]
    assert driver.select_best(linear, rows, keys) == linear

    static = [run("c", "static", 0.0), run("d", "static", 0.5), run("e", "static", 0.5)]
    rows = [
        {"group": "schedule.alpha=0.0", "level": 0, "final_mean": -3.0, "runs": 1},
        {"group": "schedule.alpha=0.5", "level": 0, "final_mean": -2.0, "runs": 2},
        {"group": "schedule.alpha=0.5", "level": 1, "final_mean": 9.0, "runs": 2},  # followers
    ]
    assert driver.select_best(static, rows, driver.LABEL_KEYS["static"]) == static[1:]
    # a group still missing seeds does not win on fewer of them
    rows[0]["final_mean"] = -1.0
    assert driver.select_best(static, rows, driver.LABEL_KEYS["static"]) == static[1:]
    rows[0]["runs"] = 2
    assert driver.select_best(static, rows, driver.LABEL_KEYS["static"]) == static[:1]


def test_the_headline_grid_holds_every_env_with_a_headline(tmp_path: Path) -> None:
    """results/thesis/headline/: one figure with a row per env that has a headline (SMARL linear
    beside MADDPG) and one table of their final returns; envs without one are left out."""
    import numpy as np

    from smarl.plot import Curve, RunData, write_curves

    driver = load_driver()
    driver.RESULTS = tmp_path

    def run(env: str, algo: str, seed: int, final: float) -> RunData:
        config = {"algo.name": algo, "schedule.name": "linear", "seed": seed, "env.name": env}
        steps = np.array([100, 200])
        scalars = {
            f"eval/return/{role}": Curve(steps, np.array([0.0, final + shift]))
            for role, shift in (("leader", 0.0), ("follower_1", 10.0))
        }
        return RunData(
            Path(f"{env}/{algo}_{seed}"), config, ["leader", "follower_1"], [0, 1], scalars
        )

    for env in ("highway_hard", "market"):
        (tmp_path / env / "headline").mkdir(parents=True)
        runs = [
            run(env, algo, s, -s - (5 if algo == "maddpg" else 0))
            for algo in ("smarl", "maddpg")
            for s in (0, 2)
        ]
        write_curves(runs, "eval/return", tmp_path / env / "headline" / "curves_eval_return.csv")
    (tmp_path / "keep_away" / "maddpg").mkdir(parents=True)  # no headline yet: not drawn

    figure = driver.plot_headline_grid()
    assert figure == tmp_path / "headline" / "eval_return.png" and figure.is_file()
    table = (tmp_path / "headline" / "final_eval_return.md").read_text().splitlines()[4:]
    assert [line.split(" | ")[0] for line in table] == ["| highway_hard"] * 4 + ["| market"] * 4
    assert "| highway_hard | algo=maddpg | leader | 2 | -6 ± 1.4 |" in table  # -5, -7


def test_a_second_process_takes_the_jobs_last_first_and_skips_what_another_holds(
    tmp_path: Path,
) -> None:
    """``run --reverse`` lists the jobs last first; just before a job starts, one that has
    finished, or that a live process of this host trains, is left to it."""
    plan = thesis(tmp_path, "run", "--dry-run", "--reverse", "market", "maddpg", "--", *TINY)
    order = [
        line.split("would run: ")[1][:2] for line in plan.stdout.splitlines() if "would" in line
    ]
    assert order == ["2_", "1_", "0_"]

    driver = load_driver()
    marker = tmp_path / "launched"
    command = [sys.executable, "-c", f"open({str(marker)!r}, 'a').write('x')"]
    finished, held, free = (tmp_path / name for name in ("finished", "held", "free"))
    for folder in (finished, held, free):
        folder.mkdir()
    (finished / "summary.json").write_text("{}")
    host = socket.gethostname()
    (held / "run.claim").write_text(f"pid {os.getpid()} host {host}\n")  # alive: this process
    gone = subprocess.run(
        [sys.executable, "-c", "import os; print(os.getpid())"],
        capture_output=True,
        text=True,
        check=True,
    ).stdout.strip()
    (free / "run.claim").write_text(f"pid {gone} host {host}\n")  # its process has exited
    assert driver.launch(finished, command) == 0 and driver.launch(held, command) == 0
    assert not marker.exists()  # neither was launched
    assert driver.launch(free, command) == 0 and marker.read_text() == "x"
