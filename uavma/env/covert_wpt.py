"""Gymnasium environment ``uavma/CovertWPT-v0`` (SPEC §6; paper §V-A).

One episode is one mission of T slots.  In slot t the agent's normalized action is projected to
a feasible physical action (:class:`~uavma.layers.projection.ActionProjection`); the UAV transmits from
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
``evaluate_plan`` on the executed actions reproduces every slot of the episode exactly.  The
transition itself is :meth:`uavma.env.mission.MissionModel.step`, shared with the vector environment.

With ``action.layer: feasible`` the :class:`~uavma.layers.feasible.FeasibleLayer` follows the paper's
projection: every slot is covert, the UAV never leaves the area and every episode ends within the
arrival radius, whatever the action.  ``info["layer_moved"]`` says how far each of its projections
moved the action (``covert``, ``interference`` in sqrt(W); ``arrival`` in m/s; zeros under
``paper``), and ``action.projection_penalty`` times the normalized distance is subtracted from the
reward (``reward_terms["projection"]``).

With ``action.layer: solved`` (SPEC §11) the action is the velocity and the antenna positions only
(2 + N entries; FAP: 2, FT: N); the velocity gets the arrival projection of ``feasible`` and each
slot's precoders are :func:`uavma.solve_beams` at ``q_t`` with that slot's antennas.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any, Collection

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from uavma.env.mission import MissionModel, observation_dim
from uavma.model._array import NUMPY
from uavma.model.config import Config
from uavma.model.layout import Layout, draw_layout, layout_of, with_layout
from uavma.model.metrics import EpisodeTotals
from uavma.model.physics import SystemModel, antenna_feasible, geometry, inside_area, power_feasible, speed_feasible

__all__ = ["CovertWPTEnv", "observation_dim", "ENV_ID"]

ENV_ID = "uavma/CovertWPT-v0"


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

    def __init__(self, config: Config | dict | str | None = None, variant: str = "full",
                 layer_steps: Collection[str] | None = None) -> None:
        self.model = MissionModel.from_config(Config.coerce(config), variant, layer_steps)
        self.config = self.model.config
        self.variant = variant
        self.episode_config = self.config  # the config with this episode's layout written in
        self.system = self.model.system
        self.horizon = self.model.horizon
        self.action_space = spaces.Box(-1.0, 1.0, shape=(self.model.action_dim,), dtype=np.float32)
        self.observation_space = spaces.Box(-1.0, 1.0, shape=(self.model.observation_dim,), dtype=np.float32)
        self._targets = self.model.targets(self.config)
        self._action_shape = (self.model.action_dim,)
        self.reset()

    @property
    def projection(self) -> Any:
        return self.model.projection

    @property
    def layer(self) -> Any:
        return self.model.layer

    @property
    def reward_model(self) -> Any:
        return self.model.reward

    # -- Gymnasium API ------------------------------------------------------------------------
    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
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
        self._q = self.model.start.copy()
        self._dist = math.dist(self.model.destination.tolist(), self._q.tolist())
        self._geom = geometry(self.system, self._q, xp=NUMPY)  # of the current position, reused by step()
        self._antenna_x = self.model.initial_antennas.copy()
        self._totals = EpisodeTotals()
        return self._observation(), {
            "position": self._position3(self._q),
            "t": 0,
            "layout": layout_of(self.episode_config),
        }

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        if self._t >= self.horizon:
            raise RuntimeError("step() called after the episode ended; call reset() first")
        y = np.asarray(action, dtype=np.float64)
        if y.shape != self._action_shape:
            raise ValueError(f"action: expected shape {self._action_shape}, got {y.shape}")
        # y @ y is finite only if every entry is (a sum of squares cannot cancel): one cheap call
        # on the common path, the entry-wise test only to report an overflow or the bad entries
        if not math.isfinite(y @ y) and not np.isfinite(y).all():
            raise ValueError(f"action: contains NaN or inf at index {np.flatnonzero(~np.isfinite(y)).tolist()}")
        q = self._q
        tr = self.model.step(self.system, np.minimum(np.maximum(y, -1.0), 1.0), q, self._t, self._dist, self._geom)
        slot = tr.slot
        self._t += 1
        self._q = tr.next_position
        self._dist = tr.distance
        self._geom = geometry(self.system, tr.next_position, xp=NUMPY)
        self._antenna_x = tr.antenna_x
        energy, rate, propulsion, covert_ok = (
            float(slot.harvested_energy.sum()),
            float(slot.covert_rate),
            float(slot.propulsion_energy),
            slot.covert_ok,
        )
        self._totals.add_slot(tr.reward, energy, rate, covert_ok, propulsion)

        info: dict[str, Any] = {
            "t": self._t - 1,
            "position": self._position3(q),
            "next_position": self._position3(tr.next_position),
            "velocity": tr.velocity,
            "w_c": tr.w_c,
            "w_e": tr.w_e,
            "antenna_x": tr.antenna_x,
            "harvested_energy": slot.harvested_energy,
            "covert_rate": rate,
            "propulsion_energy": propulsion,
            "detection_error": float(slot.detection_error),
            "warden_ratio": float(slot.warden_ratio),
            "covert_ok": covert_ok,
            "power_ok": bool(power_feasible(tr.w_c, tr.w_e, self.system.max_power_w, xp=NUMPY)),
            "antenna_ok": bool(
                antenna_feasible(tr.antenna_x, self.system.array_length, self.system.wavelength, xp=NUMPY)
            ),
            "speed_ok": bool(speed_feasible(tr.velocity, self.system.max_speed)),
            "in_bounds": bool(inside_area(tr.next_position, self.system.area)),
            "left_area": tr.left_area,
            "distance_to_destination": tr.distance,
            "layer_moved": {name: float(value) for name, value in tr.moved._asdict().items()},
            "reward_terms": tr.terms,
        }
        if tr.terminated:
            info["reached"] = tr.reached
            info["episode_metrics"] = self.episode_metrics(tr.reached)
        return self._observation(), tr.reward, tr.terminated, False, info

    # -- helpers ------------------------------------------------------------------------------
    def _use_layout(self, config: Config) -> None:
        self.episode_config = config
        self.system = SystemModel.from_config(config)
        self._targets = self.model.targets(config)

    def episode_metrics(self, reached: bool) -> dict[str, float]:
        """SPEC §8 episode totals accumulated so far."""
        return dataclasses.replace(self._totals, reached=int(reached)).as_dict()

    def _position3(self, xy: np.ndarray) -> np.ndarray:
        return np.array([xy[0], xy[1], self.system.altitude])

    def _observation(self) -> np.ndarray:
        return self.model.observe(self._t, self._q, self._antenna_x, self._geom, self._targets, self.system)
