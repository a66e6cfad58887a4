"""Batched environments. Importing this package registers every built-in env."""

from smarl.envs import market  # noqa: F401
from smarl.envs.base import BatchedEnv, EnvSpec, Step

__all__ = ["BatchedEnv", "EnvSpec", "Step"]
