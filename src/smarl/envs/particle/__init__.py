"""Batched MPE particle environments (SPEC 5.2, 5.3): ``predator_prey`` and ``keep_away``.

Importing this package registers both envs and the ``mpe2`` benchmark reference.
"""

from smarl.envs.particle import keep_away, mpe2_reference, predator_prey  # noqa: F401
from smarl.envs.particle.keep_away import KeepAwayConfig, KeepAwayEnv
from smarl.envs.particle.predator_prey import PredatorPreyConfig, PredatorPreyEnv

__all__ = ["KeepAwayConfig", "KeepAwayEnv", "PredatorPreyConfig", "PredatorPreyEnv"]
