"""DDPG (Lillicrap et al. 2016, in TD3's "OurDDPG" form; SPEC §7).

The update of :class:`~uavma.agents.td3.TD3` with one critic, no target policy smoothing and an
actor step (and a target update) after every critic step; exploration noise ``N(0, 0.1^2)`` in
the normalized box.  Stable-Baselines3 relates its DDPG to its TD3 the same way.
"""

from __future__ import annotations

from dataclasses import dataclass

from uavma.agents.td3 import TD3, TD3HP

__all__ = ["DDPG", "DDPGHP"]


@dataclass(frozen=True)
class DDPGHP(TD3HP):
    n_critics: int = 1
    policy_delay: int = 1
    target_noise: float = 0.0
    noise_clip: float = 0.0


class DDPG(TD3):
    name = "ddpg"
    HP = DDPGHP
