"""One slot of the MDP (SPEC §6, §10, §11) for one mission or K at once: the transition that
:class:`~uavma.env.CovertWPTEnv` and :class:`~uavma.env.vector.CovertWPTVectorEnv` share.

:class:`MissionModel` holds everything constant about an environment (its config, variant,
projection, feasible and solved layers, reward model and the observation's constants) and
:meth:`MissionModel.step` maps a state and a normalized action to the next state, the slot's
physics and the reward.  The environments keep the state, check their inputs and build
Gymnasium's outputs; the transition itself is written once, with leading batch axes or without.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Collection, NamedTuple

import numpy as np

from uavma.errors import ConfigError
from uavma.layers.feasible import FeasibleLayer, LayerMoves
from uavma.layers.projection import ActionProjection, check_variant, ula_positions
from uavma.layers.solved import PathLayer, SolvedLayer
from uavma.model.config import Config
from uavma.model.layout import Layout
from uavma.model.physics import SlotMetrics, path_gain, slot_metrics, steering_phase
from uavma.model.reward import RewardModel
from uavma.model.system import SystemModel

__all__ = ["MissionModel", "Transition", "observation_dim"]


def observation_dim(config: Config) -> int:
    """``1 + 2N(M+1) + 2(3+M) + N-1`` (69 for the preset); under ``action.layer: path``
    ``1 + 2 + 2(3+M)`` (17): no channels or spacings of antennas the agent does not choose; one more
    (the Warden's radius over ``scenario.warden_radius_max``) where layouts carry a radius."""
    n, m = config.radio.antennas, config.num_iot
    radius = int(config.scenario.layouts_carry_radius)
    if config.action.layer == "path":
        return 1 + 2 + 2 * (3 + m) + radius
    return 1 + 2 * n * (m + 1) + 2 * (3 + m) + n - 1 + radius


class Transition(NamedTuple):
    """One slot as executed (scalars for one mission, (K, ...) arrays for K)."""

    velocity: Any  # (..., 2) m/s, executed: (q_{t+1} - q_t) / delta after the boundary clip
    w_c: Any  # (..., N) complex, sqrt(W)
    w_e: Any
    antenna_x: Any  # (..., N) m
    next_position: Any  # (..., 2) m
    left_area: Any  # (...,) bool: the commanded way-point was outside the area
    slot: SlotMetrics
    distance: Any  # (...,) ||q_{t+1} - q_d||, m
    terminated: Any  # (...,) bool: the last slot
    reached: Any  # (...,) bool: within the arrival radius (meaningful at the last slot)
    reward: Any
    terms: dict[str, Any]  # the reward's terms (RewardModel.slot_reward)
    moved: LayerMoves  # how far the action layer moved the action (zeros without one)


@dataclass(frozen=True)
class MissionModel:
    """The constants of one environment and its transition (see the module docstring).

    ``layer`` is the :class:`~uavma.layers.feasible.FeasibleLayer` of ``action.layer: feasible`` (its
    arrival step alone under ``solved`` and ``path``), None under ``paper``; ``solved`` is the
    :class:`~uavma.layers.solved.SolvedLayer` of ``action.layer: solved`` or the
    :class:`~uavma.layers.solved.PathLayer` of ``path``, None otherwise.
    """

    config: Config
    variant: str
    system: SystemModel  # of the config's own layout
    projection: ActionProjection
    layer: FeasibleLayer | None
    solved: SolvedLayer | PathLayer | None
    reward: RewardModel
    horizon: int  # T
    start: np.ndarray  # (2,) m
    destination: np.ndarray  # (2,) m
    initial_antennas: np.ndarray  # (N,) the lambda/2 ULA, m
    observed_rows: np.ndarray  # entity rows of the observed channels: covert user, then IoT nodes
    channel_scale: np.ndarray  # 1 / sqrt(path gain right below the UAV) of those rows
    side: np.ndarray  # (2,) width and height of the area, m
    radius_max: float = 0.0  # scenario.warden_radius_max, m: > 0 when the observation carries the radius

    @classmethod
    def from_config(cls, config: Config, variant: str = "full",
                    layer_steps: Collection[str] | None = None) -> "MissionModel":
        """The model of ``config`` and ``variant``; ``layer_steps`` (ablations only) overrides which
        projections of the feasible layer apply, whatever ``action.layer`` says."""
        check_variant(variant)
        system = SystemModel.from_config(config)
        action = config.action
        if action.layer == "path" and variant == "fixed_trajectory":
            raise ConfigError("variant: fixed_trajectory has no action under action.layer: path (the trajectory is "
                              "fixed and the layer solves the rest); use action.layer: solved for FT")
        solves, path = action.layer in ("solved", "path"), action.layer == "path"
        solved = (PathLayer.from_system(system, config.reward, variant) if path
                  else SolvedLayer.from_system(system, config.reward) if solves else None)
        steps = FeasibleLayer.steps_of(config) if layer_steps is None else tuple(layer_steps)
        rows = np.array([system.covert_index, *range(system.num_iot)])
        return cls(
            config=config,
            variant=variant,
            system=system,
            projection=ActionProjection.from_system(system, variant, action.beam_frame, precoders=not solves,
                                                    antennas=not path),
            layer=FeasibleLayer.from_system(system, steps) if steps else None,
            solved=solved,
            reward=RewardModel.from_system(system, config.reward, action.projection_penalty),
            horizon=config.scenario.slots,
            start=np.asarray(system.start, dtype=np.float64),
            destination=np.asarray(system.destination, dtype=np.float64),
            initial_antennas=ula_positions(system.num_antennas, system.wavelength),
            observed_rows=rows,
            # channels are observed relative to the path gain right below the UAV: (z_u / d)^(alpha/2) <= 1
            channel_scale=1.0 / np.sqrt(path_gain(system.altitude, system.ref_gain, system.exponent[rows])),
            side=system.hi - system.lo,
            radius_max=float(config.scenario.warden_radius_max),
        )

    @property
    def action_dim(self) -> int:
        return self.projection.dim

    @property
    def observation_dim(self) -> int:
        return observation_dim(self.config)

    def targets(self, config: Config) -> np.ndarray:
        """(3+M, 2) targets of the observed offsets under ``config``'s layout: destination, covert
        user, Warden, IoT nodes."""
        s = config.scenario
        return np.vstack([self.destination, s.covert_user, s.warden, np.asarray(s.iot_nodes)])

    def observe(self, t: Any, uav_xy: np.ndarray, antenna_x: np.ndarray, geom: tuple[np.ndarray, np.ndarray],
                targets: np.ndarray, system: SystemModel) -> np.ndarray:
        """The observation (docs/model.md) at slot ``t`` (...,) of a UAV at ``uav_xy`` (..., 2) with the
        previous slot's antennas (..., N), ``geom = physics.geometry(system, uav_xy)`` and the
        layout's ``targets`` (..., 3+M, 2) -> float32 (..., observation_dim)."""
        batch = uav_xy.shape[:-1]  # the attribute: np.shape's dispatch costs microseconds on one environment
        time = (np.asarray(t, dtype=np.float64) / self.horizon).reshape(*batch, 1)
        offsets = ((targets - uav_xy[..., None, :]) / self.side).reshape(*batch, -1)
        if self.radius_max > 0:  # the layout's Warden radius is part of the layout
            radius = np.broadcast_to(np.asarray(system.warden_radius, dtype=np.float64) / self.radius_max, batch)
            offsets = np.concatenate((offsets, radius[..., None]), axis=-1)
        if isinstance(self.solved, PathLayer):  # where the UAV is, when, and the layout around it
            where = 2.0 * (uav_xy - system.lo) / self.side - 1.0
            return np.concatenate((time, where, offsets), axis=-1, dtype=np.float32)
        gain, cosine = geom
        rows = self.observed_rows
        phase = steering_phase(antenna_x, cosine[..., rows], system.wavelength)  # (..., R, N)
        amplitude = (np.sqrt(gain[..., rows]) * self.channel_scale)[..., None]  # (z_u/d)^(alpha/2) <= 1
        parts = (  # ndarray.reshape: np.reshape's wrapper costs microseconds per call on one environment
            time,
            (amplitude * np.cos(phase)).reshape(*batch, -1),
            (amplitude * np.sin(phase)).reshape(*batch, -1),
            offsets,
            (antenna_x[..., 1:] - antenna_x[..., :-1]) / system.array_length,
        )
        return np.concatenate(parts, axis=-1, dtype=np.float32)

    def path_state(self, obs: np.ndarray, system: SystemModel) -> tuple[int, np.ndarray, Layout]:
        """The inverse of :meth:`observe` under ``action.layer: path`` for one observation: the slot
        ``t``, the UAV position (2,) m and the layout of the :meth:`targets` (to float32's precision)."""
        if not isinstance(self.solved, PathLayer):
            raise ValueError("path_state: the observation carries the layout only under action.layer: path")
        o = np.asarray(obs, dtype=np.float64)
        if o.shape != (self.observation_dim,):
            raise ValueError(f"obs: expected shape ({self.observation_dim},), got {o.shape}")
        uav_xy = system.lo + 0.5 * (o[1:3] + 1.0) * self.side
        end = len(o) - (self.radius_max > 0)
        targets = uav_xy + o[3:end].reshape(-1, 2) * self.side  # destination, covert user, Warden, IoT nodes
        layout = Layout.from_array(np.vstack([targets[3:], targets[1:3]]))
        if self.radius_max > 0:
            layout = layout._replace(warden_radius=float(o[-1]) * self.radius_max)
        return int(round(o[0] * self.horizon)), uav_xy, layout

    def step(self, system: SystemModel, y: np.ndarray, uav_xy: np.ndarray, t: Any, distance: Any,
             geom: tuple[np.ndarray, np.ndarray]) -> Transition:
        """Slot ``t`` of a UAV at ``uav_xy`` (``distance`` from the destination, ``geom`` its geometry)
        executing the normalized action ``y`` (entries in [-1, 1]): projection, action layer, solved
        beams, flight with the boundary clip, the slot's physics and the reward.

        ``system`` carries the layout (a vector environment's has (K, E, 2) entity positions)."""
        act = self.projection(y, xp=_NUMPY, cosine=geom[1])
        moves = None
        if self.layer is not None:
            act, moves = self.layer(act, uav_xy, self.horizon - t - 1, *geom, xp=_NUMPY, system=system)
        if self.solved is not None:  # action.layer: solved or path
            act = self.solved(system, act, uav_xy)
        q_next, left_area = system.fly(uav_xy, act.velocity)
        if uav_xy.ndim == 1:  # one mission: Python floats and bools, as Gymnasium's step returns
            left_area = bool(left_area)
            velocity = (q_next - uav_xy) / system.slot_duration if left_area else act.velocity
            after = math.dist(self.destination.tolist(), q_next.tolist())  # a list: 5x faster than iterating the array
        else:
            velocity = np.where(left_area[:, None], (q_next - uav_xy) / system.slot_duration, act.velocity)
            after = np.hypot(*(self.destination - q_next).T)
        slot = slot_metrics(system, uav_xy, act.antenna_x, act.w_c, act.w_e, velocity, xp=_NUMPY, geom=geom)
        terminated = t + 1 >= self.horizon
        reached = system.reached(after)
        covert_ok = slot.covert_ok
        energy, rate, propulsion = slot.harvested_energy.sum(-1), slot.covert_rate, slot.propulsion_energy
        if uav_xy.ndim == 1:
            energy, rate, propulsion = float(energy), float(rate), float(propulsion)
            covert_ok, reached = bool(covert_ok), bool(reached)
            terminal = self.reward.terminal(reached) if terminated else 0.0
            if moves is not None:
                moves = LayerMoves(*(float(v) for v in moves))
        else:
            covert_ok, reached = np.asarray(covert_ok, dtype=bool), np.asarray(reached, dtype=bool)
            terminal = np.where(terminated, self.reward.terminal(reached), 0.0)
        reward, terms = self.reward.slot_reward(
            energy=energy, covert_rate=rate, propulsion_energy=propulsion, left_area=left_area,
            covert_violation=not covert_ok if uav_xy.ndim == 1 else ~covert_ok, distance_before=distance,
            distance_after=after, terminal=terminal,
            layer_moved=None if moves is None else (moves.arrival, moves.covert + moves.interference))
        if moves is None:
            zero = 0.0 if uav_xy.ndim == 1 else np.zeros(len(uav_xy))
            moves = LayerMoves(zero, zero, zero)
        slot = slot._replace(covert_ok=covert_ok)
        return Transition(velocity, act.w_c, act.w_e, act.antenna_x, q_next, left_area, slot, after, terminated,
                          reached, reward, terms, moves)


def _numpy() -> Any:
    from uavma.model._array import NUMPY

    return NUMPY


_NUMPY = _numpy()
