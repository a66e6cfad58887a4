"""Algorithms. Importing this package registers every built-in algorithm."""

from smarl.algos import m3ddpg, maddpg, smarl  # noqa: F401
from smarl.algos.base import Algorithm, TrainContext

__all__ = ["Algorithm", "TrainContext"]
