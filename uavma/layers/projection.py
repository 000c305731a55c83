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

``action.beam_frame: channel`` reads the two precoder blocks as coefficients on the unit channel
directions of the covert user and the IoT nodes at ``q_t`` (with this slot's antennas), so that
aiming a beam at one of them is one coordinate instead of 2N (:meth:`ActionProjection.channel_frame`).

``action.layer: feasible`` adds :class:`~uavma.layers.feasible.FeasibleLayer` after this projection: three exact
closed-form Euclidean projections (interference, covert, arrival) that make every slot covert and
every episode arrive, whatever the action.  See docs/action-layer.md.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np

from uavma.errors import ConfigError
from uavma.model._array import component, const, namespace
from uavma.model.config import Config
from uavma.model.physics import SystemModel, steering_vector
from uavma.model.propulsion import onto_speed_disc

__all__ = ["VARIANTS", "SPACING_TEMPERATURE", "PhysicalAction", "ActionProjection", "ula_positions",
           "straight_line_velocity", "check_variant"]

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


def check_variant(variant: str) -> str:
    """``variant`` if it is one of :data:`VARIANTS`, else a ConfigError naming the allowed ones."""
    if variant not in VARIANTS:
        raise ConfigError(f"variant: must be one of {', '.join(VARIANTS)}, got {variant!r}")
    return variant


def ula_positions(num_antennas: int, wavelength: float) -> np.ndarray:
    """The half-wavelength uniform linear array ``x_n = n lambda/2`` (n = 0..N-1), in m."""
    return np.arange(num_antennas, dtype=np.float64) * (wavelength / 2.0)


def straight_line_velocity(system: "SystemModel | Config") -> np.ndarray:
    """Constant velocity (m/s) that flies start -> destination in exactly T slots."""
    if isinstance(system, Config):
        system = SystemModel.from_config(system)
    return (np.asarray(system.destination, dtype=np.float64) - np.asarray(system.start, dtype=np.float64)) / (
        system.slots * system.slot_duration
    )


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
    beam_frame: str = "raw"
    frame_entities: tuple[int, ...] = ()  # channel frame: entity rows (covert user, IoT nodes), at most N
    precoders: bool = True  # False under action.layer: solved and path (the beams come from uavma.solve_beams)
    antennas: bool = True  # False under action.layer: path (they come from uavma.solve_slot)

    @classmethod
    def from_config(cls, config: Config, variant: str = "full") -> "ActionProjection":
        return cls.from_system(SystemModel.from_config(config), variant, config.action.beam_frame)

    @classmethod
    def from_system(
        cls, system: SystemModel, variant: str = "full", beam_frame: str = "raw", precoders: bool = True,
        antennas: bool = True,
    ) -> "ActionProjection":
        """``precoders=False`` (``action.layer: solved``) drops the 4N precoder entries of the action,
        ``antennas=False`` (``action.layer: path``) its N antenna entries (the λ/2 ULA stands in for them)."""
        check_variant(variant)
        n, m = system.num_antennas, system.num_iot
        return cls(
            variant=variant,
            num_antennas=n,
            max_speed=system.max_speed,
            max_power_w=system.max_power_w,
            array_length=system.array_length,
            wavelength=system.wavelength,
            fixed_velocity=straight_line_velocity(system),
            fixed_antenna_x=ula_positions(n, system.wavelength),
            cumsum_matrix=np.triu(np.ones((n - 1, n)), k=1),
            beam_frame=beam_frame,
            # the channel frame's directions: the covert user, then IoT nodes 1..N-1 (SystemModel's rows)
            frame_entities=(system.covert_index, *range(m))[:n],
            precoders=precoders,
            antennas=antennas,
        )

    @property
    def has_velocity(self) -> bool:
        return self.variant != "fixed_trajectory"

    @property
    def has_antennas(self) -> bool:
        """The action holds the antenna positions (not FAP, and not under ``action.layer: path``)."""
        return self.antennas and self.variant != "fixed_antenna"

    @property
    def dim(self) -> int:
        """Action dimension D: 2 + 4N + N for ``full`` (27 for the preset); 2 + N without the precoders."""
        n = self.num_antennas
        return 2 * self.has_velocity + 4 * n * self.precoders + n * self.has_antennas

    def labels(self) -> list[str]:
        """Names of the action dimensions, in order."""
        n = self.num_antennas
        names = ["vx", "vy"] if self.has_velocity else []
        for part in ("re_w_c", "im_w_c", "re_w_e", "im_w_e") if self.precoders else ():
            names += [f"{part}[{i}]" for i in range(n)]
        if self.has_antennas:
            names += ["span"] + [f"spacing_logit[{i}]" for i in range(n - 1)]
        return names

    def __call__(self, y: Array, xp: Any = None, cosine: Array | None = None) -> PhysicalAction:
        """Project ``y`` (..., D) with entries in [-1, 1] to a feasible :class:`PhysicalAction`.

        ``cosine`` (..., E): the direction cosines at ``q_t`` (:func:`uavma.model.physics.geometry`),
        needed by the ``channel`` beam frame only.
        """
        xp = namespace(xp, y)
        n = self.num_antennas
        i = 0
        batch = y.shape[:-1]
        if self.has_velocity:
            v = onto_speed_disc(self.max_speed * y[..., 0:2], self.max_speed, xp)
            i = 2
        else:
            v = xp.zeros((*batch, 2), dtype=y.dtype) + const(xp, self.fixed_velocity, y)  # a fresh array
        antenna_x = self._antennas(y, i + 4 * n * self.precoders, xp)
        if not self.precoders:  # action.layer: solved fills them in
            zero = xp.zeros((*batch, n), dtype=xp.complex128)
            return PhysicalAction(velocity=v, w_c=zero, w_e=zero, antenna_x=antenna_x)

        block = y[..., i : i + 4 * n]
        if self.beam_frame == "channel":
            w_c, w_e = self._channel_precoders(block, antenna_x, cosine, xp)
        else:
            # precoders: sqrt(p_max) y per real/imaginary part, then the Euclidean projection onto the
            # ball ||w_c||^2 + ||w_e||^2 <= p_max (scale by sqrt(p_max / P) when P > p_max)
            power = self.max_power_w * (block * block).sum(-1)
            block = (
                block
                * (math.sqrt(self.max_power_w) * xp.sqrt(self.max_power_w / xp.maximum(power, self.max_power_w)))[
                    ..., None
                ]
            )
            parts = block.reshape((*batch, 2, 2, n))  # [c/e][re/im][n]; the method: xp.reshape's dispatch costs ~1 us
            w = parts[..., 0, :] + 1j * parts[..., 1, :]  # (..., 2, N) complex
            w_c, w_e = w[..., 0, :], w[..., 1, :]
        return PhysicalAction(velocity=v, w_c=w_c, w_e=w_e, antenna_x=antenna_x)

    def _antennas(self, y: Array, i: int, xp: Any) -> Array:
        """Antenna positions from the span and spacing logits at column ``i`` of ``y``."""
        n = self.num_antennas
        if self.has_antennas:
            span = (component(y, i) + 1.0) / 2.0
            free = self.array_length - (n - 1) * self.wavelength / 2.0
            # kappa*y lies in [-4, 4], so exp needs no max-shift
            e = xp.exp(SPACING_TEMPERATURE * y[..., i + 1 : i + n])
            ratios = e / e.sum(-1)[..., None]
            spacing = ratios * (span * free)[..., None] + self.wavelength / 2.0
            # x_1 = 0, x_{n+1} = x_n + delta_n: a cumulative sum, as a product with a 0/1 matrix
            return spacing @ const(xp, self.cumsum_matrix, y)
        return xp.zeros((*y.shape[:-1], n), dtype=y.dtype) + const(xp, self.fixed_antenna_x, y)

    def antenna_action(self, antenna_x: np.ndarray) -> np.ndarray:
        """The span and spacing entries (..., N) of the action whose antennas (:meth:`_antennas`) are
        nearest to ``antenna_x`` (..., N, increasing): exact where every spacing ratio is within the
        softmax's reach of the largest (``e^(-2 kappa)``), else with the small spacings raised to it."""
        n = self.num_antennas
        half = self.wavelength / 2.0
        free = self.array_length - (n - 1) * half
        slack = np.maximum(np.diff(np.asarray(antenna_x, dtype=np.float64), axis=-1) - half, 0.0)
        total = slack.sum(-1, keepdims=True)
        span = np.clip(2.0 * total / free - 1.0, -1.0, 1.0)
        ratios = np.where(total > 0, slack / np.where(total > 0, total, 1.0), 1.0 / (n - 1))
        with np.errstate(divide="ignore"):
            logits = np.log(ratios) / SPACING_TEMPERATURE
        logits = np.clip(logits - logits.max(-1, keepdims=True) + 1.0, -1.0, 1.0)
        return np.concatenate([span, logits], axis=-1)

    def channel_frame(self, antenna_x: Array, cosine: Array, xp: Any = None) -> Array:
        """The ``channel`` beam frame (..., N, N): its columns are the unit channel directions
        ``a_i / sqrt(N)`` from antennas ``antenna_x`` (..., N) of the covert user and IoT nodes
        1..N-1, in that order (at most N of them; ``cosine`` (..., E) as from
        :func:`uavma.model.physics.geometry`), followed, when there are fewer than N entities, by the unit
        vectors ``e_k`` of the remaining single antennas.  Precoders are ``w = frame @ c``."""
        xp = namespace(xp, antenna_x)
        n, k = self.num_antennas, len(self.frame_entities)
        rows = xp.take(cosine, const(xp, np.asarray(self.frame_entities)), axis=cosine.ndim - 1)
        directions = steering_vector(antenna_x, rows, self.wavelength, xp) / math.sqrt(n)  # (..., k, N)
        frame = xp.matrix_transpose(directions)
        if k < n:
            eye = const(xp, np.eye(n, dtype=np.complex128)[:, k:], frame)
            frame = xp.concat([frame, xp.zeros((*frame.shape[:-1], n - k), dtype=frame.dtype) + eye], axis=-1)
        return frame

    def _channel_precoders(self, block: Array, antenna_x: Array, cosine: Array | None, xp: Any) -> tuple[Array, Array]:
        """``w = sqrt(p_max) frame @ c`` for the coefficients ``c`` of ``block`` (..., 4N), then the
        Euclidean projection onto the power ball, as in the raw frame."""
        if cosine is None:
            raise ValueError("cosine: action.beam_frame 'channel' needs the direction cosines at the UAV's position")
        n = self.num_antennas
        parts = block.reshape((*block.shape[:-1], 2, 2, n))  # [c/e][re/im][n]
        coefficients = parts[..., 0, :] + 1j * parts[..., 1, :]  # (..., 2, N)
        frame = self.channel_frame(antenna_x, cosine, xp)
        w = math.sqrt(self.max_power_w) * (frame[..., None, :, :] @ coefficients[..., None])[..., 0]  # (..., 2, N)
        power = (xp.real(w) ** 2 + xp.imag(w) ** 2).sum(-1).sum(-1)
        w = w * xp.sqrt(self.max_power_w / xp.maximum(power, self.max_power_w))[..., None, None]
        return w[..., 0, :], w[..., 1, :]
