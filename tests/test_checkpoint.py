"""Checkpoint I/O: verified, atomic, weights-only (never runs code from a file), last K kept."""

from __future__ import annotations

import hashlib
import json
import os
import pickle
import random
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch
from omegaconf import OmegaConf

from smarl.algos.smarl import SmarlConfig
from smarl.checkpoint import (
    CheckpointError,
    capture_rng,
    check_same_run,
    list_checkpoints,
    load_checkpoint,
    load_latest,
    restore_rng,
    save_checkpoint,
)
from smarl.config import ConfigError, config_container, typed_config


def state(value: float) -> dict:
    return {"weights": torch.full((64, 64), value), "step": int(value), "nested": [{"x": None}]}


def write_sidecar_for(path: Path) -> None:
    """A sidecar that matches the file's bytes, as an attacker crafting a checkpoint would."""
    data = path.read_bytes()
    sidecar = {
        "format": "smarl-checkpoint",
        "version": 1,
        "file": path.name,
        "bytes": len(data),
        "sha256": hashlib.sha256(data).hexdigest(),
    }
    path.with_suffix(".json").write_text(json.dumps(sidecar))


class WritesMarker:
    """Unpickling this runs ``exec``: it would create the marker file."""

    def __init__(self, marker: Path) -> None:
        self.marker = marker

    def __reduce__(self):
        return (exec, (f"open({str(self.marker)!r}, 'w').write('code ran')",))


def test_round_trip_and_keep_last_k(tmp_path):
    for step in (1, 2, 3, 4, 5):
        save_checkpoint(tmp_path, state(step), step, keep=2)
    assert [c.env_steps for c in list_checkpoints(tmp_path)] == [4, 5]
    assert sorted(p.name for p in tmp_path.iterdir()) == [
        "step_000000000004.json",
        "step_000000000004.pt",
        "step_000000000005.json",
        "step_000000000005.pt",
    ]
    path, loaded = load_latest(tmp_path)
    assert path.name == "step_000000000005.pt"
    assert torch.equal(loaded["weights"], state(5)["weights"]) and loaded["step"] == 5
    assert loaded["nested"] == [{"x": None}]
    assert load_latest(tmp_path / "empty") is None


def test_truncated_checkpoint_is_detected_and_the_previous_one_loads(tmp_path, capsys):
    save_checkpoint(tmp_path, state(1), 1, keep=3)
    latest = save_checkpoint(tmp_path, state(2), 2, keep=3)
    data = latest.read_bytes()
    latest.write_bytes(data[: len(data) // 2])  # cut mid-file
    with pytest.raises(CheckpointError, match=r"truncated or corrupt: \d+ bytes, the sidecar says"):
        load_checkpoint(latest)
    path, loaded = load_latest(tmp_path)
    assert path.name == "step_000000000001.pt" and loaded["step"] == 1
    assert "skipping checkpoint" in capsys.readouterr().err

    flipped = bytearray(data)
    flipped[len(data) // 2] ^= 0xFF  # same length, one byte changed
    latest.write_bytes(bytes(flipped))
    with pytest.raises(CheckpointError, match="SHA-256 does not match"):
        load_checkpoint(latest)

    (tmp_path / "step_000000000001.pt").write_bytes(b"")
    with pytest.raises(CheckpointError, match="no usable checkpoint"):
        load_latest(tmp_path)


def test_kill_during_a_write_leaves_the_previous_checkpoint_latest(tmp_path, monkeypatch):
    save_checkpoint(tmp_path, state(1), 1, keep=3)

    def killed(src, dst):  # the process dies after writing the temp file, before the rename
        raise KeyboardInterrupt

    monkeypatch.setattr(os, "replace", killed)
    with pytest.raises(KeyboardInterrupt):
        save_checkpoint(tmp_path, state(2), 2, keep=3)
    monkeypatch.undo()
    assert list(tmp_path.glob(".step_000000000002.pt.tmp*"))  # the half-done write is there
    path, loaded = load_latest(tmp_path)
    assert path.name == "step_000000000001.pt" and loaded["step"] == 1


def test_a_checkpoint_without_sidecar_is_an_interrupted_write(tmp_path):
    save_checkpoint(tmp_path, state(1), 1, keep=3)
    save_checkpoint(tmp_path, state(2), 2, keep=3)
    (tmp_path / "step_000000000002.json").unlink()
    with pytest.raises(CheckpointError, match="no sidecar .*interrupted write"):
        load_checkpoint(tmp_path / "step_000000000002.pt")
    assert load_latest(tmp_path)[1]["step"] == 1


@pytest.mark.filterwarnings("ignore:Detected pickle protocol")  # the raw pickle.dump file
@pytest.mark.parametrize("writer", ["torch.save", "pickle.dump"])
def test_a_pickle_payload_is_refused_without_running_it(tmp_path, writer):
    marker = tmp_path / "marker"
    payload = {"algo": WritesMarker(marker), "loop": {"env_steps": 1}}
    path = tmp_path / "step_000000000001.pt"
    if writer == "torch.save":
        torch.save(payload, path)
    else:
        with open(path, "wb") as handle:
            pickle.dump(payload, handle)
    write_sidecar_for(path)

    with pytest.raises(CheckpointError, match="refused to load .*weights_only"):
        load_checkpoint(path)
    assert not marker.exists()
    with pytest.raises(CheckpointError, match="no usable checkpoint"):
        load_latest(tmp_path)
    assert not marker.exists()

    # The payload is live: an unrestricted load does run it (so the checks above can fail).
    if writer == "torch.save":
        torch.load(path, weights_only=False)
    else:
        with open(path, "rb") as handle:
            pickle.load(handle)
    assert marker.read_text() == "code ran"


def test_global_generators_round_trip():
    torch.manual_seed(1), np.random.seed(2), random.seed(3)
    np.random.standard_normal()  # a cached Gaussian in NumPy's state
    saved = capture_rng()
    first = (torch.rand(3), np.random.rand(3), [random.random() for _ in range(3)])
    torch.manual_seed(9), np.random.seed(9), random.seed(9)
    restore_rng(saved)
    again = (torch.rand(3), np.random.rand(3), [random.random() for _ in range(3)])
    assert torch.equal(first[0], again[0])
    assert np.array_equal(first[1], again[1]) and first[2] == again[2]


def test_saved_config_comes_back_typed(compose):
    cfg = compose(["algo=smarl", "env=predator_prey", "schedule=linear", "algo.tau=0.02"])
    container = config_container(cfg)
    restored = typed_config(container)
    assert config_container(restored) == container
    assert OmegaConf.get_type(restored.algo) is SmarlConfig
    with pytest.raises(ConfigError, match="does not fit the schemas"):
        typed_config({**container, "algo": {**container["algo"], "taux": 1.0}})
    with pytest.raises(CheckpointError, match=r"differs in: seed"):
        check_same_run(container, {**container, "seed": 7}, Path("x.pt"))
    check_same_run(container, {**container, "progress": True}, Path("x.pt"))  # allowed


def test_a_run_from_before_the_config_split_is_refused_in_one_line(compose, tmp_path):
    """smarl <= 0.1.0 saved a flat algo config (algo.actor_hidden, algo.noise_std, ...)."""
    container = config_container(compose(["algo=maddpg"]))
    flat = {k: v for k, v in container["algo"].items() if k not in ("model", "critic")}
    flat.update(actor_hidden=[64, 64], twin_critics=False, exploration="gaussian", noise_std=0.3)
    old = {**container, "algo": flat}
    with pytest.raises(ConfigError, match=r"from smarl before algo.model/critic/exploration"):
        typed_config(old)
    run_dir = tmp_path / "old_run"
    (run_dir / ".hydra").mkdir(parents=True)
    (run_dir / ".hydra" / "config.yaml").write_text(OmegaConf.to_yaml(old))
    done = subprocess.run(
        [sys.executable, "-m", "smarl.cli", f"resume={run_dir}"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert done.returncode != 0 and "Traceback" not in done.stderr
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and "algo.actor_hidden" in lines[0], done.stderr


def test_a_setting_added_since_the_checkpoint_compares_at_its_default(compose):
    """A checkpoint written before an option existed resumes when the option is at its
    default (new options default to the old behaviour) and is refused when it is not."""
    container = config_container(compose(["algo=maddpg", "env=market"]))
    older = {**container, "algo": {k: v for k, v in container["algo"].items() if k != "tau"}}
    check_same_run(older, container, Path("x.pt"))  # tau at its default: the same run
    changed = {**container, "algo": {**container["algo"], "tau": 0.5}}
    with pytest.raises(CheckpointError, match=r"differs in: algo"):
        check_same_run(older, changed, Path("x.pt"))
    unknown = {**container, "algo": {**container["algo"], "retired_option": 1}}
    with pytest.raises(CheckpointError, match=r"differs in: algo"):
        check_same_run(unknown, container, Path("x.pt"))


def test_a_changed_default_of_an_inert_key_does_not_refuse_a_resume(compose):
    """The Newton guard's default changed from null to 0.1 while policy-path runs were
    checkpointed: there it changes nothing, so it is not compared; on the implicit path a
    different guard is another run."""
    container = config_container(compose(["algo=smarl", "env=market"]))
    assert container["algo"]["follower_response"] == "policy"
    unguarded = {**container, "algo": {**container["algo"], "implicit_max_newton_step": None}}
    check_same_run(unguarded, container, Path("x.pt"))
    implicit = {**container, "algo": {**container["algo"], "follower_response": "implicit"}}
    bare = {**implicit, "algo": {**implicit["algo"], "implicit_max_newton_step": None}}
    with pytest.raises(CheckpointError, match=r"differs in: algo"):
        check_same_run(bare, implicit, Path("x.pt"))
    with pytest.raises(CheckpointError, match=r"differs in: algo"):  # the path itself differs
        check_same_run(unguarded, implicit, Path("x.pt"))
