"""The system model: the one derived view of a configuration (SPEC §2-§3).

Every formula of :mod:`uavma.model.physics` takes a :class:`SystemModel`; the action projection,
the feasible layer, the reward, the environment, ``evaluate_plan`` and the Planner read the
scenario through it rather than through the config.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from functools import cached_property
from typing import Any

import numpy as np

from uavma.model._array import const as _const
from uavma.model._array import namespace as _ns
from uavma.model.config import Config, UavPower

__all__ = ["SystemModel"]

Array = Any


@dataclass(frozen=True)
class SystemModel:
    """The one derived view of a :class:`~uavma.model.config.Config`: every constant of the model,
    extracted once, and the mission's geometry (start, destination, area, arrival radius, the
    way-points of a plan and the arrival test).  The action projection, the feasible layer, the
    reward, the environment, ``evaluate_plan`` and the Planner read the scenario through it."""

    entity_xy: np.ndarray  # (E, 2): IoT nodes, covert user, Warden
    exponent: np.ndarray  # (E,) path-loss exponents alpha_i
    num_iot: int
    altitude: float
    ref_gain: float  # beta_0, linear
    noise_w: float  # sigma^2, W
    wavelength: float
    array_length: float
    num_antennas: int
    eh_efficiency: float
    slot_duration: float
    max_power_w: float
    max_speed: float
    area: tuple[float, float, float, float]
    covertness: float
    steering: str
    uav_power: UavPower
    warden_radius: float = 0.0  # m: covertness is checked over the Warden's disc (warden_disc)
    start: tuple[float, float] = (0.0, 0.0)  # q_0, m
    destination: tuple[float, float] = (0.0, 0.0)  # q_d, m
    arrival_radius: float = 0.0  # m
    slots: int = 1  # T

    @classmethod
    def from_config(cls, config: Config) -> "SystemModel":
        s, r = config.scenario, config.radio
        pe = r.pathloss_exponent
        m = len(s.iot_nodes)
        return cls(
            entity_xy=np.array([*s.iot_nodes, s.covert_user, s.warden], dtype=np.float64),
            exponent=np.array([pe.iot] * m + [pe.covert, pe.warden], dtype=np.float64),
            num_iot=m,
            altitude=float(s.altitude),
            ref_gain=r.ref_gain,
            noise_w=r.noise_power_w,
            wavelength=float(r.wavelength),
            array_length=float(r.array_length),
            num_antennas=int(r.antennas),
            eh_efficiency=float(r.eh_efficiency),
            slot_duration=float(s.slot_duration),
            max_power_w=float(r.max_power_w),
            max_speed=float(s.max_speed),
            area=tuple(float(a) for a in s.area),  # type: ignore[arg-type]
            covertness=float(r.covertness),
            steering=r.steering,
            uav_power=config.uav_power,
            warden_radius=float(s.warden_radius),
            start=(float(s.start[0]), float(s.start[1])),
            destination=(float(s.destination[0]), float(s.destination[1])),
            arrival_radius=float(s.arrival_radius),
            slots=int(s.slots),
        )

    @property
    def covert_index(self) -> int:
        return self.num_iot

    @cached_property
    def lo(self) -> np.ndarray:
        """(x_min, y_min) of the area, m (computed once: the environments read it every step)."""
        return np.array([self.area[0], self.area[2]])

    @cached_property
    def hi(self) -> np.ndarray:
        """(x_max, y_max) of the area, m."""
        return np.array([self.area[1], self.area[3]])

    def fly(self, uav_xy: np.ndarray, velocity: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """One slot of the environment's flight: the next way-point ``q + v delta`` (..., 2) clipped
        onto the area, and whether the commanded one left it (...,) bool."""
        commanded = uav_xy + velocity * self.slot_duration
        q_next = np.minimum(np.maximum(commanded, self.lo), self.hi)
        return q_next, (q_next != commanded).any(-1)

    def waypoints(self, velocity: Array, xp: Any = None) -> Array:
        """``q_0..q_T`` (..., T+1, 2) of flying ``velocity`` (..., T, 2) from the start:
        ``q_{t+1} = q_t + v_t delta``."""
        xp = _ns(xp, velocity)
        start = _const(xp, np.asarray(self.start, dtype=np.float64), velocity)
        flown = start + xp.cumulative_sum(velocity * self.slot_duration, axis=velocity.ndim - 2)
        return xp.concat([xp.zeros_like(flown[..., :1, :]) + start, flown], axis=-2)

    def reached(self, distance: Array) -> Array:
        """The arrival test ``||q_T - q_d|| <= arrival_radius`` on the distance ``||q_T - q_d||`` (m)."""
        return distance <= self.arrival_radius

    @property
    def warden_index(self) -> int:
        return self.num_iot + 1

    def take_rows(self, rows: np.ndarray) -> "SystemModel":
        """This model for the rows ``rows`` of a batch: itself where the layout is shared, the rows'
        own layouts where ``entity_xy`` carries one per row (K, E, 2), as a vector environment's does."""
        if self.entity_xy.ndim == 2:
            return self
        return dataclasses.replace(self, entity_xy=self.entity_xy[rows])
