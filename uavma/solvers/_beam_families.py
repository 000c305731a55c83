"""Helpers of :mod:`uavma.solvers.beams` over the Warden's disc (NumPy): the closed-form power split of
two fixed beam directions, the Warden's channel at given direction cosines, an orthonormal basis of a
vector's complement, and per-slot selection of solutions.  The one-direction solve itself is the
compiled :mod:`uavma.solvers._beam_kernel`."""

from __future__ import annotations

from typing import Any, NamedTuple

import numpy as np

from uavma.model.physics import SystemModel, steering_vector

Array = Any


def power_split(e_c: Array, e_e: Array, snr: Array, leak: Array, masking: Array, rho: float,
                p_max: Array | None = None) -> tuple[Array, Array]:
    """The best covert share ``p`` of the power for fixed beam directions, and the value it gives.

    In units where the rate's weight is 1 (nats) and the power is 1: the covert beam's direction
    harvests ``e_c`` and gives the user the SNR ``snr`` per unit power and the Warden ``leak``; the
    energy beam's harvests ``e_e`` and gives the Warden ``masking``.  With the whole power used
    (more of the energy beam only adds energy and masking), the value
    ``p e_c + (1 - p) e_e + ln(1 + p snr)`` is concave in ``p``, and the covert constraint
    ``p leak <= rho ((1 - p) masking + 1)`` is ``p <= p_max``: the maximizer is the stationary point
    ``1 / (e_e - e_c) - 1 / snr`` clipped to ``[0, p_max]``.  A given ``p_max`` replaces the cap
    of the one constraint (the Warden's disc has many).  The arithmetic is
    :func:`uavma.solvers._split.split_value`'s, which the slot solver's kernel calls too.
    """
    from uavma.solvers._split import split_ufunc

    if p_max is None:
        p_max = np.minimum(1.0, rho * (masking + 1.0) / np.maximum(leak + rho * masking, 1e-300))
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        return split_ufunc(e_c, e_e, snr, p_max)


def _complement(v: np.ndarray) -> np.ndarray:
    """An orthonormal basis (K, N, N-1) of the orthogonal complement of each ``v`` (K, N): the last
    N-1 columns of the Householder reflection that maps ``v`` onto the first axis."""
    n = v.shape[-1]
    u = v / np.sqrt(_abs2(v).sum(-1))[:, None]
    first = u[:, 0].copy()
    u[:, 0] += first / np.maximum(np.abs(first), 1e-300) + (first == 0)  # adding the phase of v_0: no cancellation
    u /= np.sqrt(_abs2(u).sum(-1))[:, None]
    reflection = np.eye(n) - 2.0 * u[:, :, None] * u.conj()[:, None, :]
    return reflection[:, :, 1:]


def _abs2(v: np.ndarray) -> np.ndarray:
    return v.real * v.real + v.imag * v.imag


def _warden_channel(system: SystemModel, antenna_x: np.ndarray, gain: np.ndarray, cosine: np.ndarray) -> np.ndarray:
    """The Warden's channel (..., N) at direction cosines ``cosine`` (...) with path gain ``gain``."""
    return (
        np.sqrt(gain)[..., None]
        * np.asarray(steering_vector(antenna_x, cosine[..., None], system.wavelength, xp=np))[..., 0, :]
    )


def _put(a: np.ndarray, rows: np.ndarray, b: np.ndarray) -> np.ndarray:
    out = a.copy()
    out[rows] = b
    return out


def _where(mask: np.ndarray, a: NamedTuple, b: NamedTuple) -> NamedTuple:
    """Per slot, ``a`` where ``mask`` else ``b`` (two tuples of arrays of one type, slots first)."""
    return type(a)(*(np.where(mask.reshape(-1, *[1] * (u.ndim - 1)), u, v) for u, v in zip(a, b, strict=True)))


def _scatter(full: NamedTuple, rows: np.ndarray, part: NamedTuple) -> NamedTuple:
    """``full`` with its ``rows`` replaced by ``part``."""
    return type(full)(*(_put(u, rows, v) for u, v in zip(full, part, strict=True)))
