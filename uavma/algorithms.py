"""The names of the agents (``uavma train --algo``, ``make_agent``), in a module without torch so
that the command line can list them without importing the agents."""

from __future__ import annotations

__all__ = ["ALGORITHMS"]

#: Every agent of SPEC §7; :mod:`uavma.agents` maps each to its class.
ALGORITHMS: tuple[str, ...] = ("moe-sac", "sac", "td3", "ddpg", "random")
