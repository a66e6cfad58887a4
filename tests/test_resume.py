"""Resume is exact: a run killed (SIGKILL) after a checkpoint and resumed with
``smarl-run resume=<run folder>`` ends with the summary (returns, losses, quantities, counters)
and the TensorBoard curves of the same run never interrupted, bit for bit on CPU."""

from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from conftest import learning_curves, stable

from smarl.checkpoint import CheckpointError, list_checkpoints
from smarl.cli import resume_argv
from smarl.config import ConfigError
from smarl.plot import read_scalars
from smarl.runner import train

CLI = [sys.executable, "-m", "smarl.cli"]

# SMARL on the market: the checkpoint at 1280 comes after 32 updates (optimiser moments,
# targets, noise annealing in flight), 64 updates follow it.
MARKET = [
    "algo=smarl",
    "total_steps=2560",
    "num_envs=64",
    "warmup_steps=640",
    "batch_size=64",
    "updates_per_step=0.05",
    "eval_interval=1280",
    "eval_episodes=4",
    "log_interval=512",  # not a divisor of 1280: the checkpoint holds a part-filled log window
    "checkpoint_interval=1280",
    "progress=false",
]
# predator_prey with parameter noise, observation normalisation and the critics' action
# standardisation: the checkpoint at 200 is
# inside the random warm-up (warm-up generator), mid-episode (physical state, env generator,
# running returns); after it come episode truncations, the replay ring wrapping around
# (buffer_size < total_steps) and all the updates.
PREDATOR_PREY = [
    "env=predator_prey",
    "algo=smarl",
    "algo/exploration=param_noise",
    "algo.obs_norm=true",
    "algo.critic.action_norm_rate=0.05",
    "total_steps=480",
    "num_envs=4",
    "warmup_steps=240",
    "batch_size=32",
    "buffer_size=400",
    "updates_per_step=0.25",
    "eval_interval=200",
    "eval_episodes=2",
    "log_interval=100",
    "checkpoint_interval=200",
    "progress=false",
]
# highway with 3-step rows: the checkpoint at 240 holds a full n-step window (the steps whose
# rows are not yet in the buffer), with overtakes, crashes and 20-step episodes around it.
HIGHWAY_NSTEP = [
    "env=highway_easy",
    "algo=smarl",
    "n_step=3",
    "env.episode_length=20",
    "total_steps=480",
    "num_envs=8",
    "warmup_steps=160",
    "batch_size=32",
    "updates_per_step=0.1",
    "eval_interval=240",
    "eval_episodes=2",
    "log_interval=100",
    "checkpoint_interval=240",
    "progress=false",
]
CASES = {
    "market": (MARKET, 1280),
    # alpha fed back from the leader's returns: its window and alpha live in the checkpoint
    "market_adaptive": ([*MARKET, "schedule=adaptive", "schedule.window=40"], 1280),
    "predator_prey": (PREDATOR_PREY, 200),
    "highway_nstep": (HIGHWAY_NSTEP, 240),
}


def kill_after_checkpoint(overrides: list[str], run_dir: Path, step: int) -> None:
    """Start a run in a subprocess and SIGKILL it as soon as its checkpoint at ``step`` exists."""
    sidecar = run_dir / "checkpoints" / f"step_{step:012d}.json"
    process = subprocess.Popen(
        [*CLI, *overrides, f"hydra.run.dir={run_dir}"],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
    )
    deadline = time.monotonic() + 180
    while not sidecar.exists():
        if process.poll() is not None:
            pytest.fail(f"run ended before its checkpoint: {process.stderr.read().decode()}")
        if time.monotonic() > deadline:
            process.kill()
            pytest.fail("no checkpoint within 180 s")
        time.sleep(0.01)
    os.kill(process.pid, signal.SIGKILL)
    process.wait()
    assert process.returncode == -signal.SIGKILL
    if (run_dir / "summary.json").exists():
        pytest.fail("the run finished before it was killed: make it longer")


@pytest.mark.parametrize("case", sorted(CASES))
def test_sigkill_then_resume_equals_uninterrupted(compose, tmp_path, case):
    overrides, step = CASES[case]
    reference = train(compose(overrides), tmp_path / "reference")

    run_dir = tmp_path / "killed"
    kill_after_checkpoint(overrides, run_dir, step)
    left = [c.env_steps for c in list_checkpoints(run_dir / "checkpoints")]
    assert left and max(left) < int(reference["env_steps"])  # killed mid-run

    done = subprocess.run(
        [*CLI, f"resume={run_dir}"], capture_output=True, text=True, timeout=300, cwd=tmp_path
    )
    assert done.returncode == 0, done.stderr
    resumed = json.loads((run_dir / "summary.json").read_text())
    assert resumed["process"]["resumed_from"].endswith(f"step_{max(left):012d}.pt")
    assert stable(resumed) == stable(reference)
    assert resumed["losses"]["critic_loss"] and all(
        math.isfinite(x) for x in resumed["losses"]["critic_loss"]
    )
    # The curves continue in the same folder: the killed process's events after its checkpoint
    # are purged, none is duplicated or lost.
    curves = learning_curves(tmp_path / "reference")
    assert any(t.startswith("eval/return/") for t in curves), sorted(curves)  # not vacuous
    assert any(t.startswith("train/") for t in curves), sorted(curves)
    assert learning_curves(run_dir) == curves
    assert list((run_dir / "tb" / "hparams").glob("events.out.tfevents.*"))
    assert not list(tmp_path.glob("outputs"))  # no new Hydra run folder was made


def test_resume_after_final_checkpoint_and_without_checkpoint(compose, tmp_path):
    """Killed after the final checkpoint (before summary.json), resuming only finishes the
    summary, without a second final evaluation point; with no checkpoint at all, it starts
    over; both give the uninterrupted run's summary."""
    overrides = [*MARKET, "total_steps=1280", "checkpoint_interval=0"]
    reference = train(compose(overrides), tmp_path / "a")
    (tmp_path / "a" / "summary.json").unlink()
    again = train(compose(overrides), tmp_path / "a", resume=True)
    assert stable(again) == stable(reference)
    assert again["process"]["resumed_from"].endswith("step_000000001280.pt")
    eval_steps = read_scalars(tmp_path / "a" / "tb")["eval/return/firm0_L0"].steps.tolist()
    assert eval_steps == [1280]

    fresh = train(compose(overrides), tmp_path / "b", resume=True)
    assert fresh["process"]["resumed_from"] is None
    assert stable(fresh) == stable(reference)


def test_resume_refuses_a_checkpoint_of_another_config(compose, tmp_path):
    overrides = [*MARKET, "total_steps=640", "warmup_steps=64"]
    train(compose(overrides), tmp_path)
    with pytest.raises(CheckpointError, match="different config.*seed"):
        train(compose([*overrides, "seed=5"]), tmp_path, resume=True)


def test_a_second_fresh_run_in_the_same_folder_is_refused(compose, tmp_path):
    """Two fresh runs in one folder (launched in the same clock tick, or a folder reused)
    would overwrite each other's checkpoints and logs: the second is refused in one line,
    resuming the first is not."""
    overrides = [*MARKET, "total_steps=640", "warmup_steps=64", "checkpoint_interval=0"]
    first = train(compose(overrides), tmp_path)
    with pytest.raises(ConfigError, match="already holds a run.*resume="):
        train(compose(overrides), tmp_path)
    assert stable(train(compose(overrides), tmp_path, resume=True)) == stable(first)


def test_a_resume_is_refused_while_the_run_still_trains(compose, tmp_path):
    """A resume started while the run's own process lives (its claim names a live process of
    this host) would interleave two writers in one folder: refused; once that process has
    exited, the resume takes the claim over."""
    import socket

    overrides = [*MARKET, "total_steps=640", "warmup_steps=64", "checkpoint_interval=0"]
    first = train(compose(overrides), tmp_path)
    other = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"])
    try:
        claim = f"pid {other.pid} host {socket.gethostname()}\n"
        (tmp_path / "run.claim").write_text(claim)
        with pytest.raises(ConfigError, match=f"being trained now by process {other.pid}"):
            train(compose(overrides), tmp_path, resume=True)
    finally:
        other.kill()
        other.wait()
    assert stable(train(compose(overrides), tmp_path, resume=True)) == stable(first)
    assert (tmp_path / "run.claim").read_text().split()[1] == str(os.getpid())


def test_resume_command_line(tmp_path):
    run_dir = tmp_path / "run"
    (run_dir / ".hydra").mkdir(parents=True)
    (run_dir / ".hydra" / "config.yaml").write_text("seed: 0\n")
    args = resume_argv([f"resume={run_dir}", "progress=false"])
    assert f"hydra.run.dir='{run_dir.resolve()}'" in args and "hydra.output_subdir=null" in args
    assert resume_argv(["seed=1"]) == ["seed=1"]  # not a resume: untouched
    with pytest.raises(SystemExit, match="drop: seed=2"):
        resume_argv([f"resume={run_dir}", "seed=2"])
    with pytest.raises(SystemExit, match="not a run folder"):
        resume_argv([f"resume={tmp_path / 'nowhere'}"])
    with pytest.raises(SystemExit, match="cannot be used with -m"):
        resume_argv(["-m", f"resume={run_dir}"])
