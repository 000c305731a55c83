"""The normalized reward of the MDP (SPEC §6; paper §V-A).

Each objective is divided by a physical reference so that the weights are O(1):
``E_ref = eta delta N p_max beta_0 z_u^-alpha_m`` (the most one node can harvest in a slot, right
below the UAV with the whole array beamed at it), ``R_ref = log2(1 + N p_max beta_0 z_u^-alpha_c / sigma^2)``
(the same for the covert user) and the hover energy ``P_hover delta``.  Written against the array
API so that the environment and the planner share it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from uavma.model.config import Config, Reward
from uavma.model.physics import SystemModel, hover_power, path_gain

__all__ = ["RewardModel"]

Array = Any


@dataclass(frozen=True)
class RewardModel:
    weights: Reward
    energy_ref: float  # J per slot
    rate_ref: float  # bit/s/Hz
    propulsion_ref: float  # J per slot (hover)
    speed_ref: float = 1.0  # v_max, m/s
    amplitude_ref: float = 1.0  # sqrt(p_max), sqrt(W)
    layer_penalty: float = 0.0  # action.projection_penalty

    @classmethod
    def from_config(cls, config: Config) -> "RewardModel":
        return cls.from_system(SystemModel.from_config(config), config.reward, config.action.projection_penalty)

    @classmethod
    def from_system(cls, system: SystemModel, weights: Reward, projection_penalty: float = 0.0) -> "RewardModel":
        """The references of SPEC §6 from the system model: the most one node (the covert user)
        gets right below the UAV with the whole array beamed at it, and the hover energy."""
        n_p = system.num_antennas * system.max_power_w
        at_altitude = path_gain(system.altitude, n_p * system.ref_gain, system.exponent)  # (E,)
        return cls(
            weights=weights,
            energy_ref=system.eh_efficiency * system.slot_duration * float(at_altitude[0]),
            rate_ref=math.log2(1.0 + float(at_altitude[system.covert_index]) / system.noise_w),
            propulsion_ref=hover_power(system.uav_power) * system.slot_duration,
            speed_ref=system.max_speed,
            amplitude_ref=math.sqrt(system.max_power_w),
            layer_penalty=projection_penalty,
        )

    def objective(self, total_energy: Array, covert_rate: Array, propulsion_energy: Array) -> Array:
        """``w_energy sum_m E_m / E_ref + w_rate R_c / R_ref - w_propulsion E_u / (P_hover delta)`` per slot."""
        w = self.weights
        return (
            (w.w_energy / self.energy_ref) * total_energy
            + (w.w_rate / self.rate_ref) * covert_rate
            - (w.w_propulsion / self.propulsion_ref) * propulsion_energy
        )

    def penalty(self, left_area: Array, covert_violation: Array) -> Array:
        """``boundary_penalty [left the area] + covert_penalty [xi* < 1 - xi]`` (to be subtracted)."""
        w = self.weights
        return w.boundary_penalty * left_area + w.covert_penalty * covert_violation

    def projection_penalty(self, velocity_moved: Array, precoders_moved: Array) -> Array:
        """``projection_penalty (||dv|| / v_max + (||dw_c|| + ||dw_e||) / sqrt(p_max))``: how far the
        feasible action layer moved the action, normalized like the action box (to be subtracted)."""
        return self.layer_penalty * (velocity_moved / self.speed_ref + precoders_moved / self.amplitude_ref)

    def shaping(self, distance_before: Array, distance_after: Array) -> Array:
        """``w_shaping (||q_t - q_d|| - ||q_{t+1} - q_d||)``: progress towards the destination, per metre."""
        return self.weights.w_shaping * (distance_before - distance_after)

    def terminal(self, reached: Array) -> Array:
        """``+arrival_bonus`` when the last way-point is within the arrival radius, else ``-arrival_bonus``
        (a bool or a bool array)."""
        return self.weights.arrival_bonus * (2.0 * reached - 1.0)

    def slot_reward(self, energy: Array, covert_rate: Array, propulsion_energy: Array, left_area: Array,
                    covert_violation: Array, distance_before: Array, distance_after: Array, terminal: Array,
                    layer_moved: tuple[Array, Array] | None = None) -> tuple[Array, dict[str, Array]]:
        """The reward of one slot (SPEC §6) and its terms: objective - penalties + shaping + terminal
        (``terminal``: :meth:`terminal` at the last slot, else 0) - the projection penalty of the
        feasible layer (``layer_moved``: how far it moved the velocity and the precoders; None
        without the layer).  Scalars for one environment, arrays for many."""
        r_objective = self.objective(energy, covert_rate, propulsion_energy)
        r_penalty = self.penalty(left_area, covert_violation)
        r_shaping = self.shaping(distance_before, distance_after)
        r_projection = self.projection_penalty(*layer_moved) if layer_moved is not None else 0.0
        reward = r_objective - r_penalty + r_shaping + terminal - r_projection
        return reward, {"objective": r_objective, "penalty": -r_penalty, "shaping": r_shaping, "terminal": terminal,
                        "projection": -r_projection}
