"""Gymnasium environment ``uavma/CovertWPT-v0`` (SPEC §6; paper §V-A).

One episode is one mission of T slots.  In slot t the agent's normalized action is projected to
a feasible physical action (:class:`~uavma.model.projection.ActionProjection`); the UAV transmits from
``q_t`` and then flies; a next position outside the area is clipped back onto it (and the
boundary penalty applies).  The last slot ends the episode with ``terminated=True``.

Observation (float32, every entry in [-1, 1]; 69 for the preset)::

    t/T                                                       1
    Re h, then Im h, of the covert user and IoT nodes 1..M    2 N (M+1)   at q_t with the
        (in that order), each scaled by z_u^(alpha/2)/sqrt(beta_0)        previous slot's antennas
    (x, y) offsets UAV -> destination, covert user, Warden,
        IoT nodes 1..M, divided by the area's width/height  2 (3+M)
    previous adjacent antenna spacings / L                   N-1

The ``info`` of every step carries the slot's physical quantities (the fields of
:class:`~uavma.model.metrics.PlanMetrics` for that slot), the executed physical action and the reward
terms; the last step adds ``reached`` and ``episode_metrics`` (the SPEC §8 episode totals).

The executed velocity is ``(q_{t+1} - q_t)/delta`` after the boundary clip, so that
``evaluate_plan`` on the executed actions reproduces every slot of the episode exactly.

With ``action.layer: feasible`` the :class:`~uavma.model.layer.FeasibleLayer` follows the paper's
projection: every slot is covert, the UAV never leaves the area and every episode ends within the
arrival radius, whatever the action.  ``info["layer_moved"]`` says how far each of its projections
moved the action (``covert``, ``interference`` in sqrt(W); ``arrival`` in m/s; zeros under
``paper``), and ``action.projection_penalty`` times the normalized distance is subtracted from the
reward (``reward_terms["projection"]``).
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any, Collection

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from uavma.model._array import NUMPY
from uavma.model.config import Config
from uavma.model.layout import Layout, draw_layout, layout_of, with_layout
from uavma.model.physics import (
    SystemModel,
    antenna_feasible,
    geometry,
    inside_area,
    path_gain,
    power_feasible,
    slot_metrics,
    speed_feasible,
    steering_phase,
)
from uavma.model.layer import FeasibleLayer
from uavma.model.metrics import EpisodeTotals
from uavma.model.projection import ActionProjection, check_variant, ula_positions
from uavma.model.reward import RewardModel

__all__ = ["CovertWPTEnv", "observation_dim", "observe", "ENV_ID"]

ENV_ID = "uavma/CovertWPT-v0"

#: ``info["layer_moved"]`` under ``action.layer: paper``: nothing moves.
_NOT_MOVED = {"covert": 0.0, "interference": 0.0, "arrival": 0.0}


def observation_dim(config: Config) -> int:
    """``1 + 2N(M+1) + 2(3+M) + N-1`` (69 for the preset)."""
    n, m = config.radio.antennas, config.num_iot
    return 1 + 2 * n * (m + 1) + 2 * (3 + m) + n - 1


class CovertWPTEnv(gym.Env[np.ndarray, np.ndarray]):
    """UAV-carried movable antenna: WPT to IoT nodes plus covert transmission (SPEC §6).

    Args:
        config: a :class:`~uavma.model.config.Config`, a mapping of overrides, a YAML/TOML path, or None
            for the paper preset.
        variant: ``full``, ``fixed_antenna`` (FAP) or ``fixed_trajectory`` (FT).
        layer_steps: for ablations only: which projections of the feasible layer apply (a subset of
            ``interference``, ``covert``, ``arrival``), whatever ``action.layer`` says; None (the
            default) follows the config.
    """

    metadata = {"render_modes": []}

    def __init__(self, config: Config | dict | str | None = None, variant: str = "full", layer_steps: Collection[str] | None = None) -> None:
        check_variant(variant)
        self.config = Config.coerce(config)
        self.variant = variant
        self.episode_config = self.config  # the config with this episode's layout written in
        self.system = SystemModel.from_config(self.config)
        action = self.config.action
        self.projection = ActionProjection.from_system(self.system, variant, action.beam_frame)
        self.reward_model = RewardModel.from_system(self.system, self.config.reward, action.projection_penalty)
        # action.layer: feasible -- exact covert / interference / arrival projections after the paper's
        steps = FeasibleLayer.steps_of(self.config) if layer_steps is None else tuple(layer_steps)
        self.layer = FeasibleLayer.from_system(self.system, steps) if steps else None
        s, r = self.config.scenario, self.config.radio
        self.horizon = s.slots
        self.action_space = spaces.Box(-1.0, 1.0, shape=(self.projection.dim,), dtype=np.float32)
        self.observation_space = spaces.Box(-1.0, 1.0, shape=(observation_dim(self.config),), dtype=np.float32)

        m = self.config.num_iot
        self._start = np.asarray(self.system.start, dtype=np.float64)
        self._destination = np.asarray(self.system.destination, dtype=np.float64)
        self._side = self.system.hi - self.system.lo
        self._ula = ula_positions(r.antennas, r.wavelength)
        # rows of the observed channels: covert user first, then IoT nodes 1..M
        self._obs_rows = np.array([self.system.covert_index, *range(m)])
        # channels are observed relative to the path gain right below the UAV: (z_u / d)^(alpha/2) <= 1
        self._channel_scale = 1.0 / np.sqrt(path_gain(self.system.altitude, self.system.ref_gain, self.system.exponent[self._obs_rows]))
        self._targets = self._offset_targets(self.config)
        self._action_shape = (self.projection.dim,)
        self._destination_t = tuple(s.destination)
        self.reset()

    # -- Gymnasium API ------------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict[str, Any]]:
        """Start a mission.  With ``scenario.randomize_layout`` a new layout is drawn from the seeded
        generator; ``options={"layout": Layout}`` sets one (e.g. a held-out layout) instead."""
        super().reset(seed=seed)
        layout = (options or {}).get("layout")
        if layout is None and self.config.scenario.randomize_layout:
            layout = draw_layout(self.config, self.np_random)
        if layout is not None:
            self._use_layout(with_layout(self.config, layout if isinstance(layout, Layout) else Layout(**layout)))
        elif self.episode_config is not self.config:
            self._use_layout(self.config)
        self._t = 0
        self._q = self._start.copy()
        self._dist = math.dist(self._destination_t, self._q.tolist())
        self._geom = geometry(self.system, self._q, xp=NUMPY)  # of the current position, reused by step()
        self._antenna_x = self._ula.copy()
        self._totals = EpisodeTotals()
        return self._observation(), {"position": self._position3(self._q), "t": 0, "layout": layout_of(self.episode_config)}

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        if self._t >= self.horizon:
            raise RuntimeError("step() called after the episode ended; call reset() first")
        act, moved = self._physical_action(action)
        q = self._q
        q_next, left = self.system.fly(q, act.velocity)
        left_area = bool(left)
        velocity = (q_next - q) / self.system.slot_duration if left_area else act.velocity
        slot = slot_metrics(self.system, q, act.antenna_x, act.w_c, act.w_e, velocity, xp=NUMPY, geom=self._geom)
        energy, rate = float(slot.harvested_energy.sum()), float(slot.covert_rate)
        propulsion, covert_ok = float(slot.propulsion_energy), bool(slot.covert_ok)

        dist_after = math.dist(self._destination_t, q_next.tolist())  # a list: 5x faster than iterating the array
        self._t += 1
        terminated = self._t >= self.horizon
        reached = bool(self.system.reached(dist_after))
        rm = self.reward_model
        reward, terms = rm.slot_reward(energy, rate, propulsion, left_area, not covert_ok, self._dist, dist_after, rm.terminal(reached) if terminated else 0.0,
                                       None if self.layer is None else (moved["arrival"], moved["covert"] + moved["interference"]))

        self._q = q_next
        self._dist = dist_after
        self._geom = geometry(self.system, q_next, xp=NUMPY)
        self._antenna_x = act.antenna_x
        self._totals.add_slot(reward, energy, rate, covert_ok, propulsion)

        info: dict[str, Any] = {
            "t": self._t - 1,
            "position": self._position3(q),
            "next_position": self._position3(q_next),
            "velocity": velocity,
            "w_c": act.w_c,
            "w_e": act.w_e,
            "antenna_x": act.antenna_x,
            "harvested_energy": slot.harvested_energy,
            "covert_rate": rate,
            "propulsion_energy": propulsion,
            "detection_error": float(slot.detection_error),
            "warden_ratio": float(slot.warden_ratio),
            "covert_ok": covert_ok,
            "power_ok": bool(power_feasible(act.w_c, act.w_e, self.system.max_power_w, xp=NUMPY)),
            "antenna_ok": bool(antenna_feasible(act.antenna_x, self.system.array_length, self.system.wavelength, xp=NUMPY)),
            "speed_ok": bool(speed_feasible(velocity, self.system.max_speed)),
            "in_bounds": bool(inside_area(q_next, self.system.area)),
            "left_area": left_area,
            "distance_to_destination": dist_after,
            "layer_moved": moved,
            "reward_terms": terms,
        }
        if terminated:
            info["reached"] = reached
            info["episode_metrics"] = self.episode_metrics(reached)
        return self._observation(), reward, terminated, False, info

    def _physical_action(self, action: np.ndarray) -> tuple[Any, dict[str, float]]:
        """The checked normalized action through the projection (and the feasible layer), and how far
        the layer moved it."""
        y = np.asarray(action, dtype=np.float64)
        if y.shape != self._action_shape:
            raise ValueError(f"action: expected shape {self._action_shape}, got {y.shape}")
        # y @ y is finite only if every entry is (a sum of squares cannot cancel): one cheap call
        # on the common path, the entry-wise test only to report an overflow or the bad entries
        if not math.isfinite(y @ y) and not np.isfinite(y).all():
            raise ValueError(f"action: contains NaN or inf at index {np.flatnonzero(~np.isfinite(y)).tolist()}")
        act = self.projection(np.minimum(np.maximum(y, -1.0), 1.0), xp=NUMPY, cosine=self._geom[1])
        if self.layer is None:
            return act, dict(_NOT_MOVED)
        act, layer_moves = self.layer(act, self._q, self.horizon - self._t - 1, *self._geom, xp=NUMPY, system=self.system)
        return act, {name: float(value) for name, value in layer_moves._asdict().items()}

    # -- helpers ------------------------------------------------------------------------------
    def _use_layout(self, config: Config) -> None:
        self.episode_config = config
        self.system = SystemModel.from_config(config)
        self._targets = self._offset_targets(config)

    def _offset_targets(self, config: Config) -> np.ndarray:
        """Targets of the observed offsets: destination, covert user, Warden, IoT nodes."""
        s = config.scenario
        return np.vstack([self._destination, s.covert_user, s.warden, np.asarray(s.iot_nodes)])

    def episode_metrics(self, reached: bool) -> dict[str, float]:
        """SPEC §8 episode totals accumulated so far."""
        return dataclasses.replace(self._totals, reached=int(reached)).as_dict()

    def _position3(self, xy: np.ndarray) -> np.ndarray:
        return np.array([xy[0], xy[1], self.system.altitude])

    def _observation(self) -> np.ndarray:
        return observe(self._t / self.horizon, self._q, self._antenna_x, *self._geom, self._targets, self._obs_rows, self._channel_scale, self._side, self.system)


def observe(
    t_fraction: Any, uav_xy: np.ndarray, antenna_x: np.ndarray, gain: np.ndarray, cosine: np.ndarray, targets: np.ndarray,
    rows: np.ndarray, channel_scale: np.ndarray, side: np.ndarray, system: SystemModel,
) -> np.ndarray:
    """The observation (module docstring) of one environment or, with leading batch axes, of many:
    ``t_fraction`` (...,), ``uav_xy`` (..., 2), ``antenna_x`` (..., N), ``gain``/``cosine`` (..., E),
    ``targets`` (..., 3+M, 2) -> float32 (..., 1 + 2N(M+1) + 2(3+M) + N-1)."""
    batch = uav_xy.shape[:-1]  # the attribute: np.shape's dispatch costs microseconds on one environment
    phase = steering_phase(antenna_x, cosine[..., rows], system.wavelength)  # (..., R, N)
    amplitude = (np.sqrt(gain[..., rows]) * channel_scale)[..., None]  # (z_u/d)^(alpha/2) <= 1
    parts = (  # ndarray.reshape: np.reshape's wrapper costs microseconds per call on one environment
        np.asarray(t_fraction, dtype=np.float64).reshape(*batch, 1),
        (amplitude * np.cos(phase)).reshape(*batch, -1),
        (amplitude * np.sin(phase)).reshape(*batch, -1),
        ((targets - uav_xy[..., None, :]) / side).reshape(*batch, -1),
        (antenna_x[..., 1:] - antenna_x[..., :-1]) / system.array_length,
    )
    return np.concatenate(parts, axis=-1, dtype=np.float32)
