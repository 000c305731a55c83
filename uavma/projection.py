"""Action projection (SPEC §6; paper eqs. power normalization layer and ma positions layer).

Maps a normalized action ``y`` in the box ``[-1, 1]^D`` to a *feasible* physical action: a
velocity with ``||v|| <= v_max``, precoders with ``||w_c||^2 + ||w_e||^2 <= p_max`` and antenna
positions in ``[0, L]`` with adjacent spacing ``>= lambda/2``.  Batched over leading axes and
written against the array API, so the environment (NumPy) and the planner (torch autograd) use
this same code.

Layout of ``y`` for the ``full`` variant (N antennas): velocity (2) | Re w_c (N) | Im w_c (N) |
Re w_e (N) | Im w_e (N) | total span (1) | spacing logits (N-1).  ``fixed_antenna`` drops the last
N entries (the array stays the lambda/2 ULA); ``fixed_trajectory`` drops the velocity (the UAV flies
the straight line start -> destination at constant speed).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np
from uavma._array import const, namespace
from uavma.config import Config

__all__ = ["VARIANTS", "SPACING_TEMPERATURE", "PhysicalAction", "ActionProjection", "ula_positions", "straight_line_velocity"]

VARIANTS = ("full", "fixed_antenna", "fixed_trajectory")
#: kappa of ``softmax(kappa * y)`` for the spacing ratios (SPEC §6, §9).
SPACING_TEMPERATURE = 4.0

Array = Any


class PhysicalAction(NamedTuple):
    """One (or a batch of) feasible physical action(s)."""

    velocity: Array  # (..., 2) m/s
    w_c: Array  # (..., N) complex, sqrt(W)
    w_e: Array  # (..., N) complex, sqrt(W)
    antenna_x: Array  # (..., N) m


def ula_positions(num_antennas: int, wavelength: float) -> np.ndarray:
    """The half-wavelength uniform linear array ``x_n = n lambda/2`` (n = 0..N-1), in m."""
    return np.arange(num_antennas, dtype=np.float64) * (wavelength / 2.0)


def straight_line_velocity(config: Config) -> np.ndarray:
    """Constant velocity (m/s) that flies start -> destination in exactly T slots."""
    s = config.scenario
    return (np.asarray(s.destination, dtype=np.float64) - np.asarray(s.start, dtype=np.float64)) / (s.slots * s.slot_duration)


@dataclass(frozen=True)
class ActionProjection:
    """The action projection module of one environment variant."""

    variant: str
    num_antennas: int
    max_speed: float
    max_power_w: float
    array_length: float
    wavelength: float
    fixed_velocity: np.ndarray  # used by fixed_trajectory
    fixed_antenna_x: np.ndarray  # used by fixed_antenna
    cumsum_matrix: np.ndarray  # (N-1, N) 0/1 with (spacing @ M)[n] = sum_{j<n} spacing[j]

    @classmethod
    def from_config(cls, config: Config, variant: str = "full") -> "ActionProjection":
        if variant not in VARIANTS:
            raise ValueError(f"variant: must be one of {', '.join(VARIANTS)}, got {variant!r}")
        r = config.radio
        return cls(
            variant=variant,
            num_antennas=r.antennas,
            max_speed=float(config.scenario.max_speed),
            max_power_w=float(r.max_power_w),
            array_length=float(r.array_length),
            wavelength=float(r.wavelength),
            fixed_velocity=straight_line_velocity(config),
            fixed_antenna_x=ula_positions(r.antennas, r.wavelength),
            cumsum_matrix=np.triu(np.ones((r.antennas - 1, r.antennas)), k=1),
        )

    @property
    def has_velocity(self) -> bool:
        return self.variant != "fixed_trajectory"

    @property
    def has_antennas(self) -> bool:
        return self.variant != "fixed_antenna"

    @property
    def dim(self) -> int:
        """Action dimension D: 2 + 4N + N for ``full`` (27 for the preset)."""
        n = self.num_antennas
        return 2 * self.has_velocity + 4 * n + n * self.has_antennas

    def labels(self) -> list[str]:
        """Names of the action dimensions, in order."""
        n = self.num_antennas
        names = ["vx", "vy"] if self.has_velocity else []
        for part in ("re_w_c", "im_w_c", "re_w_e", "im_w_e"):
            names += [f"{part}[{i}]" for i in range(n)]
        if self.has_antennas:
            names += ["span"] + [f"spacing_logit[{i}]" for i in range(n - 1)]
        return names

    def __call__(self, y: Array, xp: Any = None) -> PhysicalAction:
        """Project ``y`` (..., D) with entries in [-1, 1] to a feasible :class:`PhysicalAction`."""
        xp = namespace(xp, y)
        n = self.num_antennas
        i = 0
        batch = y.shape[:-1]
        if self.has_velocity:
            v = self.max_speed * y[..., 0:2]
            # radial scaling onto the disc ||v|| <= v_max (identity inside it)
            speed_sq = (v * v).sum(-1)
            v = v * xp.sqrt(self.max_speed**2 / xp.maximum(speed_sq, self.max_speed**2))[..., None]
            i = 2
        else:
            v = xp.zeros((*batch, 2), dtype=y.dtype) + const(xp, self.fixed_velocity, y)  # a fresh array

        # precoders: sqrt(p_max) y per real/imaginary part, then the Euclidean projection onto the
        # ball ||w_c||^2 + ||w_e||^2 <= p_max (scale by sqrt(p_max / P) when P > p_max)
        block = y[..., i : i + 4 * n]
        power = self.max_power_w * (block * block).sum(-1)
        block = block * (math.sqrt(self.max_power_w) * xp.sqrt(self.max_power_w / xp.maximum(power, self.max_power_w)))[..., None]
        parts = xp.reshape(block, (*batch, 2, 2, n))  # [c/e][re/im][n]
        w = parts[..., 0, :] + 1j * parts[..., 1, :]  # (..., 2, N) complex
        w_c, w_e = w[..., 0, :], w[..., 1, :]
        i += 4 * n

        if self.has_antennas:
            span = (y[..., i] + 1.0) / 2.0
            free = self.array_length - (n - 1) * self.wavelength / 2.0
            # kappa*y lies in [-4, 4], so exp needs no max-shift
            e = xp.exp(SPACING_TEMPERATURE * y[..., i + 1 : i + n])
            ratios = e / e.sum(-1)[..., None]
            spacing = ratios * (span * free)[..., None] + self.wavelength / 2.0
            # x_1 = 0, x_{n+1} = x_n + delta_n: a cumulative sum, as a product with a 0/1 matrix
            antenna_x = spacing @ const(xp, self.cumsum_matrix, y)
        else:
            antenna_x = xp.zeros((*batch, n), dtype=y.dtype) + const(xp, self.fixed_antenna_x, y)
        return PhysicalAction(velocity=v, w_c=w_c, w_e=w_e, antenna_x=antenna_x)
