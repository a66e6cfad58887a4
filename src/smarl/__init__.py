"""smarl: Stackelberg multi-agent reinforcement learning with batched torch environments."""

__version__ = "0.1.0"
