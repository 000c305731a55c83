"""The dense check of covertness over a Warden's disc, shared by the tests: the Warden's ratio at
many random positions of the disc, each with the physics' own geometry (nothing of the solvers' or
``worst_warden``'s bound)."""

from __future__ import annotations

import dataclasses

import numpy as np

from uavma import Config
from uavma.model.physics import SystemModel, beam_gains, geometry, steering_phase


def disc_points(config: Config, rng: np.random.Generator, count: int) -> np.ndarray:
    """``count`` points uniform in the disc of ``scenario.warden_radius`` around ``scenario.warden``."""
    radius = config.scenario.warden_radius
    r = radius * np.sqrt(rng.uniform(0, 1, count))
    theta = rng.uniform(0, 2 * np.pi, count)
    return np.asarray(config.scenario.warden) + np.stack([r * np.cos(theta), r * np.sin(theta)], axis=1)


def probe(system: SystemModel, points: np.ndarray) -> SystemModel:
    """A system whose entities are Wardens at ``points`` (the disc may reach outside the area)."""
    return dataclasses.replace(
        system, entity_xy=points, exponent=np.full(len(points), system.exponent[system.warden_index])
    )


def dense_rho(
    config: Config, q: np.ndarray, antenna_x, w_c, w_e, rng: np.random.Generator, count: int = 20_000
) -> np.ndarray:
    """The Warden's rho at ``count`` random positions of its disc: a dense check, with the physics'
    own geometry of each position (nothing of worst_warden's bound)."""
    system = SystemModel.from_config(config)
    gain, cosine = geometry(probe(system, disc_points(config, rng, count)), q, xp=np)
    g_c, g_e = beam_gains(gain, steering_phase(antenna_x, cosine, system.wavelength), w_c, w_e, xp=np)
    return g_c / (g_e + system.noise_w)
