"""Reinforcement learning for warpnet (vectorised Gymnasium / SB3 environments, PPO): not built yet.

This package is reserved by the project layout; nothing here is implemented in this release. The
simulator's controller interface (``warpnet.Controller``: observations (n, 9) -> controls (n, 9))
is where a trained policy will plug in.
"""

__all__: list[str] = []
