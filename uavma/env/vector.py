"""``gymnasium.make_vec("uavma/CovertWPT-v0", num_envs=K, vectorization_mode="vector_entry_point")``:
K missions stepped in one batched NumPy call.

Every sub-environment is exactly a :class:`~uavma.env.CovertWPTEnv` (same config, variant and
action layer, random layouts included): the batch goes through the same transition,
:meth:`uavma.env.mission.MissionModel.step`, and observation, with a leading axis of size K.  Autoreset is
Gymnasium's default, ``AutoresetMode.NEXT_STEP``: the step after a sub-environment's last slot
resets it (its action is ignored) and returns its first observation with reward 0.  ``reset(seed=s)``
seeds sub-environment i with ``s + i``, as ``SyncVectorEnv`` does, so the two give the same missions.

``infos`` carry, per sub-environment, the slot's physical quantities (``harvested_energy`` (K, M) J,
``covert_rate``, ``propulsion_energy``, ``detection_error``, ``warden_ratio``, ``covert_ok``,
``left_area``, ``distance_to_destination``) and, masked by ``_episode_metrics``, the SPEC §8 totals
of the episodes that ended in this step (``episode_metrics``: a dict of (K,) arrays).
"""

from __future__ import annotations

import dataclasses
from typing import Any, Collection

import numpy as np
from gymnasium import spaces
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from uavma.env.mission import MissionModel
from uavma.errors import ConfigError
from uavma.model.config import Config
from uavma.model.layout import draw_layout, with_layout
from uavma.model.metrics import METRIC_COLUMNS, EpisodeTotals
from uavma.model.physics import geometry
from uavma.model.system import SystemModel

__all__ = ["CovertWPTVectorEnv"]


class CovertWPTVectorEnv(VectorEnv):
    """K CovertWPT missions as one batched program (see the module docstring)."""

    metadata = {"autoreset_mode": AutoresetMode.NEXT_STEP, "render_modes": []}

    def __init__(self, num_envs: int = 1, config: Config | dict | str | None = None, variant: str = "full",
                 layer_steps: Collection[str] | None = None) -> None:
        if not isinstance(num_envs, int) or num_envs < 1:
            raise ValueError(f"num_envs: must be an integer >= 1, got {num_envs!r}")
        self.num_envs = num_envs
        self.model = MissionModel.from_config(Config.coerce(config), variant, layer_steps)  # of every sub-environment
        self.config = self.model.config
        s = self.config.scenario
        if s.randomize_layout and s.layouts_carry_radius:  # the solvers take one radius per call
            raise ConfigError("scenario.warden_radius_max: layouts with a Warden radius of their own run one at a "
                              "time (CovertWPTEnv); the vector environment supports it only with "
                              "scenario.randomize_layout: false (set scenario.warden_radius_max: 0 to train)")
        self.single_observation_space = spaces.Box(-1.0, 1.0, shape=(self.model.observation_dim,), dtype=np.float32)
        self.single_action_space = spaces.Box(-1.0, 1.0, shape=(self.model.action_dim,), dtype=np.float32)
        self.observation_space = batch_space(self.single_observation_space, num_envs)
        self.action_space = batch_space(self.single_action_space, num_envs)
        self._rngs = [seeding.np_random(None)[0] for _ in range(num_envs)]
        self._autoreset = np.zeros(num_envs, dtype=bool)
        self._t = np.zeros(num_envs, dtype=np.int64)
        self._q = np.zeros((num_envs, 2))
        self._dist = np.zeros(num_envs)
        system = self.model.system
        self._antenna_x = np.zeros((num_envs, system.num_antennas))
        # the SPEC §8 totals of every sub-environment's episode: EpisodeTotals of (K,) arrays
        self._totals = EpisodeTotals(**{name: np.zeros(num_envs) for name in METRIC_COLUMNS})
        self._entity_xy = np.broadcast_to(system.entity_xy, (num_envs, *system.entity_xy.shape)).copy()
        targets = self.model.targets(self.config)
        self._targets = np.broadcast_to(targets, (num_envs, *targets.shape)).copy()
        self._use_entities()

    # -- Gymnasium API ------------------------------------------------------------------------
    def reset(self, *, seed: int | list[int | None] | None = None,
              options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict[str, Any]]:
        seeds = seed if isinstance(seed, list) else [None if seed is None else seed + i for i in range(self.num_envs)]
        if len(seeds) != self.num_envs:
            raise ValueError(f"seed: expected {self.num_envs} seeds, got {len(seeds)}")
        for i, s in enumerate(seeds):
            if s is not None:
                self._rngs[i] = seeding.np_random(s)[0]
        self._reset_envs(np.ones(self.num_envs, dtype=bool))
        self._autoreset[:] = False
        return self._observation(), {}

    def step(self, actions: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        y = np.asarray(actions, dtype=np.float64)
        if y.shape != (self.num_envs, *self.single_action_space.shape):
            raise ValueError(f"actions: expected shape {(self.num_envs, *self.single_action_space.shape)}, got "
                             f"{y.shape}")
        if not np.isfinite(y).all():
            raise ValueError("actions: contain NaN or inf")
        restart = self._autoreset.copy()
        if restart.any():  # next-step autoreset: these start a new mission and ignore their action
            self._reset_envs(restart)
            fresh = (self._t[restart].copy(), self._q[restart].copy(), self._dist[restart].copy(),
                     self._antenna_x[restart].copy())
        tr = self.model.step(self._system, np.clip(y, -1.0, 1.0), self._q, self._t, self._dist, self._geom)
        slot = tr.slot
        self._t += 1
        self._q, self._dist, self._antenna_x = tr.next_position, tr.distance, tr.antenna_x
        self._totals.add_slot(tr.reward, slot.harvested_energy.sum(-1), slot.covert_rate, slot.covert_ok,
                              slot.propulsion_energy)
        infos: dict[str, Any] = {
            "harvested_energy": slot.harvested_energy,
            "covert_rate": slot.covert_rate,
            "propulsion_energy": slot.propulsion_energy,
            "detection_error": slot.detection_error,
            "warden_ratio": slot.warden_ratio,
            "covert_ok": slot.covert_ok,
            "left_area": tr.left_area,
            "distance_to_destination": tr.distance,
        }
        reward, terminated = tr.reward, tr.terminated
        if terminated.any():
            infos["episode_metrics"] = {name: value.copy() for name, value in self._totals.as_dict().items()}
            infos["episode_metrics"]["reached"] = tr.reached.astype(np.float64)
            infos["_episode_metrics"] = terminated & ~restart
        if restart.any():  # undo the step of the sub-environments that only reset
            self._t[restart], self._q[restart], self._dist[restart], self._antenna_x[restart] = fresh
            self._zero_totals(restart)
            reward = np.where(restart, 0.0, reward)
            terminated = terminated & ~restart
        self._geom = geometry(self._system, self._q)
        self._autoreset = terminated.copy()
        return self._observation(), reward, terminated, np.zeros(self.num_envs, dtype=bool), infos

    @property
    def uav_xy(self) -> np.ndarray:
        """(K, 2) m: every sub-environment's UAV position now (a copy)."""
        return self._q.copy()

    # -- helpers ------------------------------------------------------------------------------
    def _reset_envs(self, mask: np.ndarray) -> None:
        """Start new missions in the sub-environments of ``mask`` (a new layout each, if random)."""
        model = self.model
        if self.config.scenario.randomize_layout:
            for i in np.flatnonzero(mask):
                layout = with_layout(self.config, draw_layout(self.config, self._rngs[i]))
                self._entity_xy[i] = SystemModel.from_config(layout).entity_xy
                self._targets[i] = model.targets(layout)
            self._use_entities()
        self._t[mask] = 0
        self._q[mask] = model.start
        self._dist[mask] = np.hypot(*(model.destination - model.start))
        self._antenna_x[mask] = model.initial_antennas
        self._zero_totals(mask)
        self._geom = geometry(self._system, self._q)

    def _zero_totals(self, mask: np.ndarray) -> None:
        for value in self._totals.as_dict().values():
            value[mask] = 0.0

    def _use_entities(self) -> None:
        # one SystemModel whose entity positions carry the batch axis: (K, E, 2)
        self._system = dataclasses.replace(self.model.system, entity_xy=self._entity_xy.copy())
        self._geom = geometry(self._system, self._q)

    def _observation(self) -> np.ndarray:
        return self.model.observe(self._t, self._q, self._antenna_x, self._geom, self._targets, self._system)
