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
from typing import Any, NamedTuple

import numpy as np

from uavma.model._array import component
from uavma.model._array import const as _const
from uavma.model._array import namespace as _ns
from uavma.model._warden_kernel import GRID as WARDEN_GRID
from uavma.model.propulsion import hover_power, propulsion_energy, propulsion_power, speed_squared
from uavma.model.system import SystemModel

__all__ = ["SystemModel", "SlotMetrics", "path_gain", "direction_cosine", "geometry", "steering_phase",
           "steering_vector", "channels", "beam_gains", "covert_rate", "harvested_energy", "propulsion_power",
           "propulsion_energy", "hover_power", "warden_powers", "optimal_threshold", "detection_error",
           "detection_error_at", "max_covert_ratio", "COVERT_MARGIN", "slot_metrics", "power_feasible",
           "antenna_feasible", "speed_feasible", "inside_area", "FEASIBILITY_RTOL", "warden_disc", "worst_warden",
           "WARDEN_GRID"]

Array = Any  # a NumPy array or a torch tensor

#: Relative tolerance of the feasibility checks, so that exact projections pass despite rounding.
FEASIBILITY_RTOL = 1e-9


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
    """Channel vectors ``h_i = sqrt(g_i) a_i`` from a UAV at ``uav_xy`` (..., 2) to every entity:
    complex (..., E, N)."""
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
    w_re, w_im = w.real, w.imag  # the attributes: xp.real/xp.imag cost a dispatch each on one slot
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


#: The covert projection and the beam solver aim for ``rho <= (1 - COVERT_MARGIN) rho_max``, so that
#: rounding in the physics' own evaluation of rho never flips the covert flag.
COVERT_MARGIN = 1e-6


# ---------------------------------------------------------------------------------------------
# one slot, composed


#: Boundary points of the disc on which the extreme ``ula`` cosines are found.
_BOUNDARY_POINTS = 256


def warden_disc(system: SystemModel, uav_xy: Array, xp: Any = None) -> tuple[Array, Array, Array]:
    """``(g_max, c_lo, c_hi)`` (...,) of the Warden's disc of radius ``warden_radius`` seen from ``uav_xy``.

    Every Warden position p in the disc has path gain ``g(p) <= g_max`` (the gain at the disc's
    point nearest to the UAV) and direction cosine ``c(p)`` in ``[c_lo, c_hi]`` (``paper``: from the
    nearest to the farthest horizontal distance, exact; ``ula``: the extremes over
    :data:`_BOUNDARY_POINTS` points of the boundary circle, where they lie since the ``ula`` cosine
    has no critical point inside the disc).  With radius 0 this is the nominal Warden.
    """
    xp = _ns(xp, uav_xy)
    w = system.warden_index
    z_sq = system.altitude**2
    offset = _const(xp, system.entity_xy[..., w, :]) - uav_xy  # (..., 2), UAV -> nominal Warden
    radius = system.warden_radius
    h0 = xp.sqrt((offset * offset).sum(-1))
    near = xp.maximum(h0 - radius, 0.0)
    gain = path_gain(xp.sqrt(near * near + z_sq), system.ref_gain, float(system.exponent[w]))
    if system.steering == "paper":  # c = h / sqrt(h^2 + z^2), increasing in the horizontal distance h
        far = h0 + radius
        return gain, near / xp.sqrt(near * near + z_sq), far / xp.sqrt(far * far + z_sq)
    angle = np.linspace(0.0, 2.0 * math.pi, _BOUNDARY_POINTS, endpoint=False)
    ring = _const(xp, radius * np.stack([np.cos(angle), np.sin(angle)], axis=-1), uav_xy)  # (B, 2)
    pts = offset[..., None, :] + ring  # (..., B, 2)
    c = pts[..., 0] / xp.sqrt((pts * pts).sum(-1) + z_sq)
    # between two boundary points the circle leaves their chord by at most R (1 - cos(pi/B)), and
    # the cosine changes by at most 1/d <= 1/z_u per metre: widen the range by that much
    slack = radius * (1.0 - math.cos(math.pi / _BOUNDARY_POINTS)) / system.altitude
    return gain, xp.min(c, axis=-1) - slack, xp.max(c, axis=-1) + slack


def _ratio_at(
    gain: Array, cosine: Array, antenna_x: Array, w_c: Array, w_e: Array, system: SystemModel, xp: Any
) -> tuple[Array, Array]:
    """``rho`` and ``|a^H w_e|^2`` at cosines (..., K) with gain ``gain`` (...,)."""
    g = gain[..., None] + 0.0 * cosine
    gain_c, gain_e = beam_gains(g, steering_phase(antenna_x, cosine, system.wavelength), w_c, w_e, xp)
    return gain_c / (gain_e + system.noise_w), gain_e


def worst_warden(
    system: SystemModel, uav_xy: Array, antenna_x: Array, w_c: Array, w_e: Array, xp: Any = None
) -> tuple[Array, Array]:
    """The worst case of ``rho`` over the Warden's disc: ``(rho, cosine)`` (...,).

    With radius 0 it is the nominal Warden's rho.  Otherwise the bound of :func:`warden_disc` (gain
    ``g_max`` at every cosine of ``[c_lo, c_hi]``) is maximized over the cosine by branch and bound
    from :data:`WARDEN_GRID` cells, certified: no cosine of the interval has a ratio above ``rho``
    by more than the factor ``1 + CERTIFY_TOL`` (``1e-8``; :mod:`uavma.model._warden_kernel`).  The
    found ``cosine`` is a worst-case position; ``rho`` at it is what the covert constraint checks
    (docs/model.md, "An uncertain Warden").
    """
    xp = _ns(xp, uav_xy)
    gain, lo, hi = warden_disc(system, uav_xy, xp)
    if system.warden_radius <= 0:
        rho, _ = _ratio_at(gain, lo[..., None], antenna_x, w_c, w_e, system, xp)
        return rho[..., 0], lo
    # the search (compiled, uavma.model._warden_kernel) runs on values without gradients; rho is then
    # evaluated at the found position with them: by the envelope theorem its gradient is that of the maximum
    from uavma.model._warden_kernel import worst_rows

    d_gain, d_lo, d_hi, d_x, d_c, d_e = (_numpy(_detached(v)) for v in (gain, lo, hi, antenna_x, w_c, w_e))
    shape = np.broadcast_shapes(d_gain.shape, d_x.shape[:-1], d_c.shape[:-1], d_e.shape[:-1])
    n = d_x.shape[-1]
    rows = (np.ascontiguousarray(np.broadcast_to(v, shape).reshape(-1)) for v in (d_gain, d_lo, d_hi))
    beams = (np.ascontiguousarray(np.broadcast_to(v, (*shape, n)).reshape(-1, n)) for v in (d_x, d_c, d_e))
    found = np.empty(int(np.prod(shape, dtype=np.int64)))
    worst_rows(*rows, 2.0 * math.pi / system.wavelength, system.noise_w, *beams, found)
    found = found.reshape(shape)
    # the worst position as a fraction of the cosine interval, so that its gradient follows the disc
    width = d_hi - d_lo
    frac = _const(xp, (found - d_lo) / np.where(width > 0, width, 1.0), uav_xy)
    cosine = lo + (hi - lo) * frac
    rho, _ = _ratio_at(gain, cosine[..., None], antenna_x, w_c, w_e, system, xp)
    return rho[..., 0], cosine


def _numpy(value: Array) -> np.ndarray:
    return value.numpy() if hasattr(value, "numpy") else np.asarray(value)


def _detached(value: Array) -> Array:
    """``value`` without autograd history (torch); NumPy arrays as they are."""
    return value.detach() if hasattr(value, "detach") else value


class SlotMetrics(NamedTuple):
    """Per-slot physical quantities; every field carries the batch shape of the inputs."""

    harvested_energy: Array  # (..., M) J
    covert_rate: Array  # (...,) bit/s/Hz
    propulsion_energy: Array  # (...,) J
    detection_error: Array  # (...,) xi*
    warden_ratio: Array  # (...,) rho = (zeta1 - zeta0) / zeta0 (the worst over the disc when warden_radius > 0)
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
    rate = covert_rate(component(gain_c, c), component(gain_e, c), system.noise_w, xp)
    gain_c_w = component(gain_c, w)
    zeta0, _ = warden_powers(gain_c_w, component(gain_e, w), system.noise_w)
    rho = gain_c_w / zeta0  # = (zeta1 - zeta0) / zeta0 without the cancellation
    if system.warden_radius > 0:  # the worst case over the Warden's disc
        rho, _ = worst_warden(system, uav_xy, antenna_x, w_c, w_e, xp)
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
    power = xp.real(xp.vecdot(w_c, w_c) + xp.vecdot(w_e, w_e))  # vecdot conjugates its first argument
    return power <= max_power_w * (1.0 + FEASIBILITY_RTOL)


def antenna_feasible(antenna_x: Array, array_length: float, wavelength: float, xp: Any = None) -> Array:
    """All ``x_n`` in ``[0, L]`` and adjacent spacings ``x_{n+1} - x_n >= lambda/2``."""
    xp = _ns(xp, antenna_x)
    tol = FEASIBILITY_RTOL * array_length
    # with every spacing >= lambda/2 > 0 the positions are sorted: checking the ends suffices
    spaced = (antenna_x[..., 1:] - antenna_x[..., :-1] >= wavelength / 2 - tol).all(-1)
    return spaced & (component(antenna_x, 0) >= -tol) & (component(antenna_x, -1) <= array_length + tol)


def speed_feasible(velocity: Array, max_speed: float) -> Array:
    """``||v|| <= v_max``."""
    return speed_squared(velocity) <= (max_speed * (1.0 + FEASIBILITY_RTOL)) ** 2


def inside_area(uav_xy: Array, area: tuple[float, float, float, float]) -> Array:
    """UAV horizontal position inside ``[x_min, x_max] x [y_min, y_max]`` (up to
    :data:`FEASIBILITY_RTOL` of the side, so a position clipped onto the edge counts as inside)."""
    x0, x1, y0, y1 = area
    tol = FEASIBILITY_RTOL * max(x1 - x0, y1 - y0)
    x, y = component(uav_xy, 0), component(uav_xy, 1)
    return (x >= x0 - tol) & (x <= x1 + tol) & (y >= y0 - tol) & (y <= y1 + tol)
