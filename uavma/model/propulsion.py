"""The UAV's flight (SPEC §2, paper eq. of the rotary-wing propulsion power): propulsion power and
energy, the speed and its disc.  Pure functions over NumPy arrays or torch tensors, like
:mod:`uavma.model.physics`, which re-exports them."""

from __future__ import annotations

from typing import Any

import numpy as np

from uavma.model._array import component
from uavma.model._array import namespace as _ns
from uavma.model.config import UavPower

__all__ = ["propulsion_power", "hover_power", "propulsion_energy", "speed_squared", "onto_speed_disc"]

Array = Any  # a NumPy array or a torch tensor


def propulsion_power(speed_sq: Array, p: UavPower, xp: Any = None) -> Array:
    """Rotary-wing propulsion power (W) at horizontal speed V, given ``speed_sq = V^2``.

    ``P0 (1 + 3V^2/U_tip^2) + Pi (sqrt(1 + V^4/(4 v0^4)) - V^2/(2 v0^2))^(1/2) + d0 rho s A V^3 / 2``.
    The induced term uses the identity ``sqrt(1 + u^2) - u = 1 / (sqrt(1 + u^2) + u)`` with
    ``u = V^2/(2 v0^2)``, which avoids cancellation at high speed; written in V^2 throughout
    (``V^3 = (V^2)^1.5``) so that the gradient is finite, and 0, at V = 0.
    """
    xp = _ns(xp, speed_sq)
    u = speed_sq / (2.0 * p.v0**2)
    blade = p.P0 * (1.0 + 3.0 * speed_sq / p.U_tip**2)
    induced = p.Pi / xp.sqrt(xp.sqrt(1.0 + u * u) + u)
    parasite = (0.5 * p.d0 * p.rho * p.s * p.A) * speed_sq**1.5  # V^3; d/dV^2 = 1.5 V is 0 at hover
    return blade + induced + parasite


def hover_power(p: UavPower) -> float:
    """Propulsion power at V = 0: ``P0 + Pi`` (W)."""
    return float(propulsion_power(np.float64(0.0), p, xp=np))


def propulsion_energy(velocity: Array, slot_duration: float, p: UavPower, xp: Any = None) -> Array:
    """Propulsion energy ``E_u = delta P(||v||)`` (J) of flying ``velocity`` (..., 2) for one slot."""
    xp = _ns(xp, velocity)
    return slot_duration * propulsion_power(speed_squared(velocity), p, xp)


def speed_squared(velocity: Array) -> Array:
    """``||v||^2`` of ``velocity`` (..., 2), m^2/s^2; for one velocity a NumPy scalar."""
    vx, vy = component(velocity, 0), component(velocity, 1)
    return vx * vx + vy * vy  # not ** 2: a NumPy scalar's ** is pow(), an array's is x * x


def onto_speed_disc(velocity: Array, max_speed: float, xp: Any = None) -> Array:
    """``velocity`` (..., 2) scaled radially onto the disc ``||v|| <= max_speed`` (the identity inside
    it): the Euclidean projection onto the speed constraint."""
    xp = _ns(xp, velocity)
    return velocity * xp.sqrt(max_speed**2 / xp.maximum(speed_squared(velocity), max_speed**2))[..., None]
