"""Batched environments. Importing this package registers every built-in env."""

import smarl.envs.particle  # noqa: F401
import smarl.envs.pettingzoo_adapter  # noqa: F401
from smarl.envs import highway, highway_reference, market  # noqa: F401
from smarl.envs.base import BatchedEnv, EnvSpec, Step

__all__ = ["BatchedEnv", "EnvSpec", "Step"]
