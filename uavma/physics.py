"""The system model of SPEC §2 (paper §III–§IV-A) as pure functions.

Every function is vectorized over any leading batch dimensions and works on NumPy arrays *and*
on PyTorch tensors (through the array API, ``array_api_compat``), so the environment,
:func:`uavma.evaluate_plan` and the gradient-based planner all call this one implementation.
Functions take an optional ``xp`` (the array namespace) so that hot loops can skip the lookup.

Conventions: positions in metres, ground entities at z = 0 and the UAV at ``altitude``; powers
in W, energies in J, rates in bit/s/Hz.  Entities are stacked IoT nodes first, then the covert
user, then the Warden (see :class:`SystemModel`).  Inner products are ``h^H w = sum conj(h) w``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np
from uavma._array import const as _const
from uavma._array import namespace as _ns
from uavma.config import Config, UavPower

__all__ = [
    "SystemModel",
    "SlotMetrics",
    "path_gain",
    "direction_cosine",
    "geometry",
    "steering_phase",
    "steering_vector",
    "channels",
    "beam_gains",
    "covert_rate",
    "harvested_energy",
    "propulsion_power",
    "propulsion_energy",
    "hover_power",
    "warden_powers",
    "optimal_threshold",
    "detection_error",
    "detection_error_at",
    "max_covert_ratio",
    "slot_metrics",
    "power_feasible",
    "antenna_feasible",
    "speed_feasible",
    "inside_area",
    "FEASIBILITY_RTOL",
]

Array = Any  # a NumPy array or a torch tensor

#: Relative tolerance of the feasibility checks, so that exact projections pass despite rounding.
FEASIBILITY_RTOL = 1e-9


@dataclass(frozen=True)
class SystemModel:
    """The constants of the model, extracted once from a :class:`~uavma.config.Config`."""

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
        )

    @property
    def covert_index(self) -> int:
        return self.num_iot

    @property
    def warden_index(self) -> int:
        return self.num_iot + 1


#: Added to rho inside ln(1+rho)/rho: exact for every float64 rho > 0 and gives the limit 1 at 0.
_TINY = 1e-300


# ---------------------------------------------------------------------------------------------
# channel (paper eqs. path gain, steering vector, channel vector)


def path_gain(distance: Array, ref_gain: float, exponent: Array | float) -> Array:
    """Free-space path gain ``g = beta_0 d^-alpha`` (linear power ratio)."""
    return ref_gain * distance ** (-exponent)


def direction_cosine(offset_xy: Array, distance: Array, steering: str, horizontal_sq: Array | None = None) -> Array:
    """Direction cosine ``c_i`` of the array (which lies along the x-axis) towards each entity.

    ``offset_xy`` is entity minus UAV (..., E, 2) and ``distance`` the 3-D distance (..., E).
    ``paper``: ``cos(arcsin(z_u / d))``, computed as horizontal distance over ``d`` (the same
    number, without arcsin's infinite slope when the UAV is right above the entity).
    ``ula``: ``(x_i - x_u) / d``, the physical cosine between the array axis and the line of sight.
    ``horizontal_sq`` may pass the squared horizontal distances when the caller has them.
    """
    if steering == "paper":
        if horizontal_sq is None:
            horizontal_sq = (offset_xy * offset_xy).sum(-1)
        # + 1e-300 leaves every value unchanged (to float64 precision) but keeps the gradient finite
        # right above an entity, where the horizontal distance has a cone point
        return (horizontal_sq + _TINY) ** 0.5 / distance
    if steering == "ula":
        return offset_xy[..., 0] / distance
    raise ValueError(f"steering: must be 'paper' or 'ula', got {steering!r}")


def steering_phase(antenna_x: Array, cosine: Array, wavelength: float) -> Array:
    """Phases ``2 pi / lambda * x_n * c_i`` (rad); antenna_x (..., N), cosine (..., E) -> (..., E, N)."""
    return (2.0 * math.pi / wavelength) * (cosine[..., :, None] * antenna_x[..., None, :])


def steering_vector(antenna_x: Array, cosine: Array, wavelength: float, xp: Any = None) -> Array:
    """``a_i[n] = exp(j 2 pi / lambda * x_n * c_i)``, complex (..., E, N)."""
    xp = _ns(xp, antenna_x)
    return xp.exp(1j * steering_phase(antenna_x, cosine, wavelength))


def geometry(system: "SystemModel", uav_xy: Array, xp: Any = None) -> tuple[Array, Array]:
    """Path gains ``g_i`` and direction cosines ``c_i`` from a UAV at ``uav_xy`` (..., 2) to every entity (..., E)."""
    xp = _ns(xp, uav_xy)
    offset = _const(xp, system.entity_xy) - uav_xy[..., None, :]  # (..., E, 2)
    horizontal_sq = (offset * offset).sum(-1)
    distance = xp.sqrt(horizontal_sq + system.altitude**2)
    gain = path_gain(distance, system.ref_gain, _const(xp, system.exponent))
    return gain, direction_cosine(offset, distance, system.steering, horizontal_sq)


def channels(system: "SystemModel", uav_xy: Array, antenna_x: Array, xp: Any = None) -> Array:
    """Channel vectors ``h_i = sqrt(g_i) a_i`` from a UAV at ``uav_xy`` (..., 2) to every entity: complex (..., E, N)."""
    xp = _ns(xp, uav_xy)
    gain, cosine = geometry(system, uav_xy, xp)
    return xp.sqrt(gain)[..., None] * steering_vector(antenna_x, cosine, system.wavelength, xp)


def beam_gains(gain: Array, phase: Array, w_c: Array, w_e: Array, xp: Any = None) -> tuple[Array, Array]:
    """``|h_i^H w_c|^2`` and ``|h_i^H w_e|^2`` (W) for channels ``h_i = sqrt(g_i) exp(j phase_i)``.

    ``gain`` (..., E), ``phase`` (..., E, N), ``w`` (..., N) complex.  Computed in real arithmetic,
    ``a^H w = sum_n (cos p_n - j sin p_n)(Re w_n + j Im w_n)``, which is several times faster than
    complex exponentials on large batches.
    """
    xp = _ns(xp, phase)
    cos, sin = xp.cos(phase), xp.sin(phase)
    w = xp.concat([w_c[..., None], w_e[..., None]], axis=-1)  # (..., N, 2)
    w_re, w_im = xp.real(w), xp.imag(w)
    re = cos @ w_re + sin @ w_im  # (..., E, 2)
    im = cos @ w_im - sin @ w_re
    power = gain[..., None] * (re * re + im * im)
    return power[..., 0], power[..., 1]


# ---------------------------------------------------------------------------------------------
# communication, WPT and propulsion (paper eqs. achievable rate, linear EH model, propulsion)


def covert_rate(signal: Array, interference: Array, noise_w: float, xp: Any = None) -> Array:
    """``R_c = log2(1 + |h_c^H w_c|^2 / (|h_c^H w_e|^2 + sigma^2))`` in bit/s/Hz."""
    xp = _ns(xp, signal)
    return xp.log2(1.0 + signal / (interference + noise_w))


def harvested_energy(gain_c: Array, gain_e: Array, efficiency: float, slot_duration: float) -> Array:
    """Linear EH model ``E_m = eta delta (|h_m^H w_c|^2 + |h_m^H w_e|^2)`` in J."""
    return (efficiency * slot_duration) * (gain_c + gain_e)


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
    speed_sq = velocity[..., 0] ** 2 + velocity[..., 1] ** 2
    return slot_duration * propulsion_power(speed_sq, p, xp)


# ---------------------------------------------------------------------------------------------
# the Warden's radiometer (paper Propositions 1–2)


def warden_powers(gain_c: Array, gain_e: Array, noise_w: float) -> tuple[Array, Array]:
    """Mean received powers at the Warden under H0 and H1: ``zeta0 = |h_w^H w_e|^2 + sigma^2``,
    ``zeta1 = zeta0 + |h_w^H w_c|^2``."""
    zeta0 = gain_e + noise_w
    return zeta0, zeta0 + gain_c


def optimal_threshold(zeta0: Array, rho: Array, xp: Any = None) -> Array:
    """``tau* = zeta0 (1 + rho)/rho ln(1 + rho)`` (tends to ``zeta0`` as rho -> 0)."""
    xp = _ns(xp, rho)
    return zeta0 * (1.0 + rho) * _log1p_over(rho, xp)


def detection_error(rho: Array, xp: Any = None) -> Array:
    """Minimum detection error ``xi*(rho) = P_FA + P_MD`` of the Warden at its optimal threshold.

    The Warden sees one complex Gaussian sample per slot and knows both mean powers (an
    exponential radiometer test without the 1/2 prior weights). With ``u = ln(1+rho)/rho``,
    ``xi* = 1 + (1+rho)^(-(1+rho)/rho) - (1+rho)^(-1/rho) = 1 - rho/(1+rho) * exp(-u)``;
    the right-hand form has no cancellation and gives ``xi*(0) = 1`` exactly.
    """
    xp = _ns(xp, rho)
    return 1.0 - rho / (1.0 + rho) * xp.exp(-_log1p_over(rho, xp))


def _log1p_over(rho: Array, xp: Any) -> Array:
    """``ln(1 + rho) / rho`` for rho >= 0, with its limit 1 at rho = 0 (finite gradient there too).

    Adding 1e-300 leaves every float64 rho >= 1e-284 unchanged and below that the ratio is 1.0
    either way, so this is exact in float64 without a branch.
    """
    safe = rho + _TINY
    return xp.log1p(safe) / safe


def detection_error_at(tau: Array, zeta0: Array, zeta1: Array, xp: Any = None) -> Array:
    """``P_FA + P_MD = 1 + exp(-tau/zeta0) - exp(-tau/zeta1)`` at an arbitrary threshold ``tau``."""
    xp = _ns(xp, tau)
    return 1.0 + xp.exp(-tau / zeta0) - xp.exp(-tau / zeta1)


def max_covert_ratio(covertness: float) -> float:
    """Largest ``rho`` with ``xi*(rho) >= 1 - covertness`` (0.3135 for covertness 0.1)."""
    from scipy.optimize import brentq

    if not 0.0 < covertness < 1.0:
        raise ValueError(f"covertness: must be in (0, 1), got {covertness!r}")
    f = lambda r: float(detection_error(np.float64(r), xp=np)) - (1.0 - covertness)  # noqa: E731
    hi = 1.0
    while f(hi) > 0:
        hi *= 2.0
    return brentq(f, 0.0, hi, xtol=1e-14, rtol=1e-14)


# ---------------------------------------------------------------------------------------------
# one slot, composed


class SlotMetrics(NamedTuple):
    """Per-slot physical quantities; every field carries the batch shape of the inputs."""

    harvested_energy: Array  # (..., M) J
    covert_rate: Array  # (...,) bit/s/Hz
    propulsion_energy: Array  # (...,) J
    detection_error: Array  # (...,) xi*
    warden_ratio: Array  # (...,) rho = (zeta1 - zeta0) / zeta0
    covert_ok: Array  # (...,) bool: xi* >= 1 - xi


def slot_metrics(
    system: SystemModel,
    uav_xy: Array,
    antenna_x: Array,
    w_c: Array,
    w_e: Array,
    velocity: Array,
    xp: Any = None,
    geom: tuple[Array, Array] | None = None,
) -> SlotMetrics:
    """Everything that happens in one slot: the UAV at ``uav_xy`` (..., 2) transmits ``w_c, w_e``
    (..., N) complex from antennas at ``antenna_x`` (..., N), then flies ``velocity`` (..., 2).

    ``geom`` may pass ``geometry(system, uav_xy)`` when the caller already has it.
    """
    xp = _ns(xp, uav_xy)
    gain, cosine = geom if geom is not None else geometry(system, uav_xy, xp)
    phase = steering_phase(antenna_x, cosine, system.wavelength)
    gain_c, gain_e = beam_gains(gain, phase, w_c, w_e, xp)  # (..., E)
    m, c, w = system.num_iot, system.covert_index, system.warden_index
    energy = harvested_energy(gain_c[..., :m], gain_e[..., :m], system.eh_efficiency, system.slot_duration)
    rate = covert_rate(gain_c[..., c], gain_e[..., c], system.noise_w, xp)
    zeta0, _ = warden_powers(gain_c[..., w], gain_e[..., w], system.noise_w)
    rho = gain_c[..., w] / zeta0  # = (zeta1 - zeta0) / zeta0 without the cancellation
    xi_star = detection_error(rho, xp)
    return SlotMetrics(
        harvested_energy=energy,
        covert_rate=rate,
        propulsion_energy=propulsion_energy(velocity, system.slot_duration, system.uav_power, xp),
        detection_error=xi_star,
        warden_ratio=rho,
        covert_ok=xi_star >= 1.0 - system.covertness,
    )


# ---------------------------------------------------------------------------------------------
# constraints of the optimization problem (paper eq. optimization_problem)


def power_feasible(w_c: Array, w_e: Array, max_power_w: float, xp: Any = None) -> Array:
    """``||w_c||^2 + ||w_e||^2 <= p_max`` (up to :data:`FEASIBILITY_RTOL`)."""
    xp = _ns(xp, w_c)
    power = (xp.abs(w_c) ** 2).sum(-1) + (xp.abs(w_e) ** 2).sum(-1)
    return power <= max_power_w * (1.0 + FEASIBILITY_RTOL)


def antenna_feasible(antenna_x: Array, array_length: float, wavelength: float, xp: Any = None) -> Array:
    """All ``x_n`` in ``[0, L]`` and adjacent spacings ``x_{n+1} - x_n >= lambda/2``."""
    xp = _ns(xp, antenna_x)
    tol = FEASIBILITY_RTOL * array_length
    # with every spacing >= lambda/2 > 0 the positions are sorted: checking the ends suffices
    spaced = (antenna_x[..., 1:] - antenna_x[..., :-1] >= wavelength / 2 - tol).all(-1)
    return spaced & (antenna_x[..., 0] >= -tol) & (antenna_x[..., -1] <= array_length + tol)


def speed_feasible(velocity: Array, max_speed: float) -> Array:
    """``||v|| <= v_max``."""
    speed_sq = velocity[..., 0] ** 2 + velocity[..., 1] ** 2
    return speed_sq <= (max_speed * (1.0 + FEASIBILITY_RTOL)) ** 2


def inside_area(uav_xy: Array, area: tuple[float, float, float, float]) -> Array:
    """UAV horizontal position inside ``[x_min, x_max] x [y_min, y_max]`` (up to
    :data:`FEASIBILITY_RTOL` of the side, so a position clipped onto the edge counts as inside)."""
    x0, x1, y0, y1 = area
    tol = FEASIBILITY_RTOL * max(x1 - x0, y1 - y0)
    x, y = uav_xy[..., 0], uav_xy[..., 1]
    return (x >= x0 - tol) & (x <= x1 + tol) & (y >= y0 - tol) & (y <= y1 + tol)
