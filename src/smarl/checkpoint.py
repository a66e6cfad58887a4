"""Checkpoint and run-folder I/O: atomic, verified, and never executing code from a file.

A checkpoint is two files in ``<run>/checkpoints/``:

* ``step_<n>.pt``: the state, written with :func:`torch.save` and read back with
  ``torch.load(..., weights_only=True)``. The weights-only unpickler only rebuilds tensors and
  plain containers (dict, list, tuple, str, int, float, bool, None); any other object in the file,
  e.g. one whose ``__reduce__`` would run a command, is refused before it is constructed. We use
  it rather than safetensors + JSON because a run's state is a nested mix of tensors (networks,
  optimiser moments, replay rows, RNG states) and small Python values (counters, the schedule
  position, the config): ``torch.save`` keeps that structure in one file, and weights-only
  loading gives the same guarantee that nothing in it is executed.
* ``step_<n>.json``: a sidecar with the ``.pt`` file's length and SHA-256. It is written after
  the ``.pt`` file, so a checkpoint without a sidecar is an interrupted write. Loading checks
  both, so a truncated or corrupted file is reported in one line instead of failing somewhere
  inside the unpickler (or, worse, loading garbage).

Both files are written to a temporary name, flushed with ``fsync`` and moved into place with
:func:`os.replace` (atomic on POSIX), then the folder itself is synced: a kill at any moment
leaves either the old set of checkpoints or the new one, never a half-written latest one.
:func:`load_latest` falls back to the newest checkpoint that verifies.

Every random generator that the run draws from is part of the state (:func:`capture_rng`):
torch's global generator, NumPy's and Python's ``random`` module's, next to the explicit
generators (envs, replay buffer, warm-up, exploration) that their owners' ``state_dict`` hold.
"""

from __future__ import annotations

import hashlib
import io
import json
import os
import pickle
import random
import re
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch

from smarl.config import (
    RESUME_FREE_KEYS,
    ConfigError,
    config_container,
    drop_inert,
    typed_config,
)

FORMAT = "smarl-checkpoint"
FORMAT_VERSION = 1
CHECKPOINT_DIR = "checkpoints"
_NAME = re.compile(r"^step_(\d+)\.pt$")


class CheckpointError(RuntimeError):
    """A checkpoint that is missing, incomplete, corrupt, refused or from another run."""


@dataclass(frozen=True)
class CheckpointInfo:
    """Where a checkpoint lives and what its sidecar says."""

    path: Path  # the .pt file
    env_steps: int

    @property
    def sidecar(self) -> Path:
        return self.path.with_suffix(".json")


# ---------------------------------------------------------------------- atomic writes
def _fsync_dir(folder: Path) -> None:
    """Persist a rename: the directory entry itself must reach the disk (POSIX)."""
    try:
        fd = os.open(folder, os.O_RDONLY)
    except OSError:  # e.g. platforms without directory handles
        return
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def atomic_write_bytes(path: Path, data: bytes) -> None:
    """Write ``data`` to ``path`` so that readers see the old file or the whole new one."""
    tmp = path.with_name(f".{path.name}.tmp{os.getpid()}")
    with open(tmp, "wb") as handle:
        handle.write(data)
        handle.flush()
        os.fsync(handle.fileno())
    os.replace(tmp, path)
    _fsync_dir(path.parent)


def save_atomic(obj: Any, path: Path) -> bytes:
    """``torch.save(obj, path)`` such that a kill mid-write leaves the old file, not half a new
    one; returns the bytes written."""
    buffer = io.BytesIO()
    torch.save(obj, buffer)
    data = buffer.getvalue()
    atomic_write_bytes(Path(path), data)
    return data


def checkpoint_path(folder: Path, env_steps: int) -> Path:
    return folder / f"step_{env_steps:012d}.pt"


def save_checkpoint(folder: str | Path, state: dict[str, Any], env_steps: int, keep: int) -> Path:
    """Write ``state`` as the checkpoint at ``env_steps`` and keep the newest ``keep`` ones.

    The sidecar goes last: its presence marks a complete ``.pt`` file. Older checkpoints are
    deleted only after the new one is safely on disk.
    """
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    path = checkpoint_path(folder, env_steps)
    data = save_atomic(state, path)
    sidecar = {
        "format": FORMAT,
        "version": FORMAT_VERSION,
        "file": path.name,
        "bytes": len(data),
        "sha256": hashlib.sha256(data).hexdigest(),
        "env_steps": int(env_steps),
        "torch": torch.__version__,
    }
    atomic_write_bytes(path.with_suffix(".json"), json.dumps(sidecar, indent=2).encode())
    for old in list_checkpoints(folder)[: -max(int(keep), 1)]:
        old.sidecar.unlink(missing_ok=True)  # sidecar first: a half-deleted one reads as absent
        old.path.unlink(missing_ok=True)
    return path


# ---------------------------------------------------------------------- verified reads
def list_checkpoints(folder: str | Path) -> list[CheckpointInfo]:
    """The ``step_<n>.pt`` files in ``folder``, oldest first (whether or not they verify)."""
    found = []
    for path in Path(folder).glob("step_*.pt"):
        match = _NAME.match(path.name)
        if match:
            found.append(CheckpointInfo(path, int(match.group(1))))
    return sorted(found, key=lambda info: info.env_steps)


def load_checkpoint(path: str | Path, map_location: str | torch.device = "cpu") -> dict[str, Any]:
    """The state in checkpoint ``path`` (the ``.pt`` file or its ``.json`` sidecar), verified.

    Raises :class:`CheckpointError` if the file is missing, has no sidecar (an interrupted
    write), does not match the sidecar's length or SHA-256 (truncated or corrupt), or holds
    anything besides tensors and plain containers (refused unexecuted by the weights-only
    unpickler).
    """
    path = Path(path)
    if path.suffix == ".json":
        path = path.with_suffix(".pt")
    if not path.is_file():
        raise CheckpointError(f"checkpoint {path} does not exist")
    sidecar_path = path.with_suffix(".json")
    try:
        sidecar = json.loads(sidecar_path.read_text())
    except FileNotFoundError:
        raise CheckpointError(
            f"checkpoint {path} has no sidecar {sidecar_path.name} (an interrupted write?)"
        ) from None
    except (OSError, ValueError) as err:
        raise CheckpointError(f"checkpoint sidecar {sidecar_path} is unreadable: {err}") from None
    if not isinstance(sidecar, dict) or sidecar.get("format") != FORMAT:
        raise CheckpointError(f"{sidecar_path} is not a {FORMAT} sidecar")
    if sidecar.get("version") != FORMAT_VERSION:
        raise CheckpointError(
            f"checkpoint {path} has format version {sidecar.get('version')}; "
            f"this smarl reads version {FORMAT_VERSION}"
        )
    data = path.read_bytes()  # hash and unpickle the same bytes: no window for a swap
    if len(data) != sidecar.get("bytes"):
        raise CheckpointError(
            f"checkpoint {path} is truncated or corrupt: {len(data)} bytes, "
            f"the sidecar says {sidecar.get('bytes')}"
        )
    if hashlib.sha256(data).hexdigest() != sidecar.get("sha256"):
        raise CheckpointError(f"checkpoint {path} is corrupt: its SHA-256 does not match")
    try:
        state = torch.load(io.BytesIO(data), map_location=map_location, weights_only=True)
    except pickle.UnpicklingError as err:
        first_line = str(err).strip().splitlines()[0] if str(err).strip() else type(err).__name__
        raise CheckpointError(
            f"refused to load {path}: it holds objects other than tensors and plain containers "
            f"(weights_only): {first_line}"
        ) from None
    except Exception as err:  # a malformed archive that still matches its (forged) sidecar
        raise CheckpointError(f"checkpoint {path} is unreadable: {err}") from None
    if not isinstance(state, dict):
        raise CheckpointError(f"checkpoint {path} does not hold a state dict")
    return state


def load_latest(
    folder: str | Path, map_location: str | torch.device = "cpu"
) -> tuple[Path, dict[str, Any]] | None:
    """The newest checkpoint in ``folder`` that verifies, falling back past broken ones.

    Returns ``None`` if there is no checkpoint at all; raises :class:`CheckpointError` (listing
    why each failed) if there are some but none loads. Skipped ones are reported on stderr.
    """
    errors = []
    for info in reversed(list_checkpoints(folder)):
        try:
            return info.path, load_checkpoint(info.path, map_location)
        except CheckpointError as err:
            errors.append(str(err))
            print(f"smarl: skipping checkpoint: {err}", file=sys.stderr)
    if errors:
        raise CheckpointError(f"no usable checkpoint in {folder}: " + "; ".join(errors))
    return None


# ---------------------------------------------------------------------- random generators
def capture_rng() -> dict[str, Any]:
    """The state of torch's, NumPy's and Python's global generators, as plain data."""
    np_name, np_keys, np_pos, np_has_gauss, np_gauss = np.random.get_state()
    py_version, py_internal, py_gauss = random.getstate()
    state: dict[str, Any] = {
        "torch": torch.get_rng_state(),
        "numpy": {
            "name": str(np_name),
            "keys": torch.from_numpy(np.asarray(np_keys, dtype=np.int64)),
            "pos": int(np_pos),
            "has_gauss": int(np_has_gauss),
            "gauss": float(np_gauss),
        },
        "python": {
            "version": int(py_version),
            "internal": torch.tensor(py_internal, dtype=torch.int64),
            "gauss": py_gauss,
        },
    }
    if torch.cuda.is_available() and torch.cuda.is_initialized():
        state["cuda"] = torch.cuda.get_rng_state_all()
    return state


def restore_rng(state: dict[str, Any]) -> None:
    """Inverse of :func:`capture_rng`."""
    torch.set_rng_state(state["torch"].cpu())
    np_state = state["numpy"]
    np.random.set_state(
        (
            np_state["name"],
            np_state["keys"].numpy().astype(np.uint32),
            np_state["pos"],
            np_state["has_gauss"],
            np_state["gauss"],
        )
    )
    py = state["python"]
    random.setstate((py["version"], tuple(int(x) for x in py["internal"].tolist()), py["gauss"]))
    if "cuda" in state and torch.cuda.is_available():
        torch.cuda.set_rng_state_all([s.cpu() for s in state["cuda"]])


def check_same_run(saved: dict[str, Any], current: dict[str, Any], where: Path) -> None:
    """Refuse to continue from a checkpoint written under another config.

    The saved config is read through the current schemas first, so a setting added since
    the checkpoint was written compares at its default: new options default to the old
    behaviour, so the run continues as it started. A key that is inert on both sides
    (:data:`smarl.config.INERT_UNLESS`) is not compared: its default may have changed."""
    try:
        saved = config_container(typed_config(saved))
    except ConfigError:
        pass  # a key the schemas no longer know: it shows up as a difference below
    saved, current = drop_inert(saved), drop_inert(current)
    differing = sorted(
        key
        for key in set(saved) | set(current)
        if key not in RESUME_FREE_KEYS and saved.get(key) != current.get(key)
    )
    if differing:
        raise CheckpointError(
            f"checkpoint {where} was written with a different config "
            f"(differs in: {', '.join(differing)})"
        )
