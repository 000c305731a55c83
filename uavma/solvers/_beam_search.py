"""The local ascent of one slot's beams over the Warden's disc (:mod:`uavma.solvers.beams`,
docs/beams.md method 6)."""

from __future__ import annotations

import math

import numpy as np

from uavma.solvers._beam_families import _abs2


def _polish(energy: np.ndarray, g_c: np.ndarray, g_w: np.ndarray, complement: np.ndarray, rho: float,
            w_c: np.ndarray, w_e: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """A local ascent (SLSQP, analytic gradients) of each slot's problem from the beams ``w_c, w_e``
    (K, N) at unit power, in the units where the rate weighs 1 nat: ``energy`` (K, N, N) is ``R'``,
    ``g_c`` (K, N) the user's and ``g_w`` (K, G, N) the Warden's channels per unit SNR at G directions,
    the energy beam kept in the span of ``complement`` (K, N, N-1).  Over a disc the optimum can have
    more active Warden directions than the families hold; the ascent goes on from their best candidate
    (docs/beams.md).  The returned beams are covert at the G directions only: the caller makes them
    covert over the disc.  Each slot alone: the result does not depend on its batch."""
    out_c, out_e = w_c.copy(), w_e.copy()
    for k in range(len(g_c)):
        out_c[k], out_e[k] = _ascend(energy[k], g_c[k], g_w[k], complement[k], rho, w_c[k], w_e[k])
    return out_c, out_e


def _ascend(r: np.ndarray, g_c: np.ndarray, g_w: np.ndarray, b: np.ndarray, rho: float, w_c: np.ndarray,
            w_e: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """:func:`_polish` of one slot, over ``z = (Re a, Im a, Re v, Im v)`` with ``w_c = a``, ``w_e = B v``."""
    from scipy.optimize import minimize

    n = len(g_c)
    # each covert constraint per unit of its Warden's gain: all O(rho), however strong the channel
    unit = 1.0 / np.sqrt(_abs2(g_w).sum(-1))
    warden, warden_e, r_e = unit[:, None] * g_w.conj(), unit[:, None] * (g_w.conj() @ b), b.conj().T @ r @ b

    def split(z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return z[:n] + 1j * z[n : 2 * n], z[2 * n : 3 * n - 1] + 1j * z[3 * n - 1 :]

    def pack(a: np.ndarray, v: np.ndarray) -> np.ndarray:
        return np.concatenate([a.real, a.imag, v.real, v.imag])

    def objective(z: np.ndarray) -> tuple[float, np.ndarray]:  # minus a^H R' a + v^H R~ v + ln(1 + |g_c^H a|^2)
        a, v = split(z)
        ra, rv, s = r @ a, r_e @ v, g_c.conj() @ a
        value = np.vdot(a, ra).real + np.vdot(v, rv).real + math.log1p(abs(s) ** 2)
        return -value, -2.0 * pack(ra + g_c * s / (1.0 + abs(s) ** 2), rv)

    def covert(z: np.ndarray) -> np.ndarray:  # rho (|g_k^H w_e|^2 + 1) - |g_k^H w_c|^2 >= 0, per unit gain
        a, v = split(z)
        return rho * (_abs2(warden_e @ v) + unit**2) - _abs2(warden @ a)

    def covert_jac(z: np.ndarray) -> np.ndarray:
        a, v = split(z)
        da, dv = 2.0 * (warden @ a).conj()[:, None] * warden, 2.0 * rho * (warden_e @ v).conj()[:, None] * warden_e
        return np.concatenate([-da.real, da.imag, dv.real, -dv.imag], axis=1)

    found = minimize(objective, pack(w_c, b.conj().T @ w_e), jac=True, method="SLSQP",
                     options={"maxiter": 300, "ftol": 1e-12},
                     constraints=[{"type": "ineq", "fun": lambda z: 1.0 - z @ z, "jac": lambda z: -2.0 * z},
                                  {"type": "ineq", "fun": covert, "jac": covert_jac}])
    a, v = split(found.x)
    scale = 1.0 / max(1.0, math.sqrt(found.x @ found.x))  # into the budget, if SLSQP left it a hair over
    return scale * a, scale * (b @ v)
