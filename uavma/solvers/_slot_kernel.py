"""The compiled kernel of :mod:`uavma.solvers.slot`: the coordinate search of its lower-bound model,
row by row (numba; compiled on the first call and cached on disk).

Notation as in :mod:`uavma.solvers.slot`: the atom of antenna n is ``b(x_n)`` with
``b_i(x) = sqrt(g_i) e^{-j k c_i x}`` (entity i), ``u`` holds the coefficients of the two beams on
the channels, and the Gram matrix ``K = sum_n b(x_n) b(x_n)^H`` gives every inner product with a
beam, ``h_i^H w = (K u)_i``.  Moving antenna j changes one term of that sum, so the model's value
at a candidate position costs O(entities).
"""

from __future__ import annotations

import math

import numpy as np

from uavma.solvers._jit import njit
from uavma.solvers._split import split_value


@njit(cache=True)
def _atom(amp, phase, y, out):
    """out[i] = amp_i exp(-j phase_i y)."""
    for i in range(len(amp)):
        a = phase[i] * y
        out[i] = amp[i] * complex(math.cos(a), -math.sin(a))


@njit(cache=True)
def _abs2(z):
    return z.real * z.real + z.imag * z.imag


@njit(cache=True)
def search_rows(amp, phase, u, x, nodes, user, w0, w1, spacing, length, grid, zooms, zoom_points, sweeps,
                to_nats, to_energy, per_unit, rho, energy_scale, energy_only):
    """Coordinate search of the model for every row k: ``amp, phase`` (K, E) the atoms'
    ``sqrt(g_i)`` and ``k c_i``, ``u`` (K, E, 2) the beams' coefficients, ``x`` (K, N) the arrays
    (moved in place).  Entities ``[0, nodes)`` are the IoT nodes, ``user`` the covert user and
    ``[w0, w1)`` the Warden's directions."""
    rows, e = amp.shape
    n = x.shape[1]
    g = np.linspace(0.0, length, grid)
    b = np.empty((n, e), np.complex128)
    bg = np.empty((grid, e), np.complex128)
    beta = np.empty((n, 2), np.complex128)
    betag = np.empty((grid, 2), np.complex128)
    s = np.empty((e, 2), np.complex128)
    kcol = np.empty(e, np.complex128)
    base = np.empty((e, 2), np.complex128)
    base_k = np.empty(e, np.complex128)
    scratch = np.empty((3, e), np.complex128)  # the zoom's candidate, its start and its step
    model = (nodes, user, w0, w1, to_nats, to_energy, per_unit, rho, energy_scale, energy_only)
    for k in range(rows):
        gain_sum = 0.0
        for i in range(nodes):
            gain_sum += amp[k, i] * amp[k, i]
        user_gram = n * amp[k, user] * amp[k, user]
        _row_products(amp[k], phase[k], u[k], x[k], g, user, b, bg, beta, betag, s, kcol)
        for _ in range(sweeps):
            for j in range(n):
                consts = _leave_out(u[k], b, beta, s, kcol, j, nodes, user, base, base_k, gain_sum, user_gram)
                current = _value(b[j], beta[j, 0], beta[j, 1], base, base_k, consts, *model)
                best, best_value = x[k, j], -np.inf
                for q in range(grid):
                    if not _spaced(x[k], j, g[q], spacing):
                        continue
                    v = _value(bg[q], betag[q, 0], betag[q, 1], base, base_k, consts, *model)
                    if v > best_value:
                        best, best_value = g[q], v
                best, best_value = _zoom(amp[k], phase[k], u[k], x[k], j, best, best_value, length / (grid - 1),
                                         zooms, zoom_points, spacing, length, base, base_k, consts, scratch, model)
                if best_value > current:
                    x[k, j] = best
                    _atom(amp[k], phase[k], best, b[j])
                    _beam_products(b[j], u[k], beta[j])
                    for i in range(e):
                        for r in range(2):
                            s[i, r] = base[i, r] + b[j, i] * beta[j, r]
                        kcol[i] = base_k[i] + b[j, i] * b[j, user].conjugate()


@njit(cache=True)
def _row_products(amp_k, phase_k, u_k, x_k, g, user, b, bg, beta, betag, s, kcol):
    """The atoms of row k's array (``b``) and of the grid (``bg``), their inner products with both
    beams (``beta``, ``betag``), the beams' sums over the array ``s`` and the user's column ``kcol``."""
    e = amp_k.shape[0]
    n = x_k.shape[0]
    for j in range(n):
        _atom(amp_k, phase_k, x_k[j], b[j])
    for q in range(g.shape[0]):
        _atom(amp_k, phase_k, g[q], bg[q])
        _beam_products(bg[q], u_k, betag[q])
    for j in range(n):
        _beam_products(b[j], u_k, beta[j])
    for i in range(e):
        kcol[i] = 0j
        for r in range(2):
            s[i, r] = 0j
        for j in range(n):
            for r in range(2):
                s[i, r] += b[j, i] * beta[j, r]
            kcol[i] += b[j, i] * b[j, user].conjugate()


@njit(cache=True)
def _beam_products(atom, u_k, out):
    """``out[r] = atom^H u_k[:, r]`` for both beams."""
    for r in range(2):
        acc = 0j
        for i in range(atom.shape[0]):
            acc += atom[i].conjugate() * u_k[i, r]
        out[r] = acc


@njit(cache=True)
def _leave_out(u_k, b, beta, s, kcol, j, nodes, user, base, base_k, gain_sum, user_gram):
    """Everything but antenna j's part (into ``base``, ``base_k``) and the model's constants of that."""
    e = base.shape[0]
    for i in range(e):
        for r in range(2):
            base[i, r] = s[i, r] - b[j, i] * beta[j, r]
        base_k[i] = kcol[i] - b[j, i] * b[j, user].conjugate()
    pc0 = 0.0
    ue_be = 0j
    ue_bk = 0j
    for i in range(e):
        pc0 += (u_k[i, 0].conjugate() * base[i, 0]).real
        ue_be += u_k[i, 1].conjugate() * base[i, 1]
        ue_bk += u_k[i, 1].conjugate() * base_k[i]
    q_cc = 0.0
    q_ee = 0.0
    q_kk = 0.0
    q_ke = 0j
    for i in range(nodes):
        q_cc += _abs2(base[i, 0])
        q_ee += _abs2(base[i, 1])
        q_kk += _abs2(base_k[i])
        q_ke += base_k[i].conjugate() * base[i, 1]
    return (pc0, ue_be, ue_bk, q_cc, q_ee, q_kk, q_ke, gain_sum, user_gram)


@njit(cache=True)
def _zoom(amp_k, phase_k, u_k, x_k, j, best, best_value, width, zooms, zoom_points, spacing, length, base, base_k,
          consts, scratch, model):
    """Refine antenna j's best grid position ``zooms`` times on ``zoom_points`` around it."""
    e = amp_k.shape[0]
    cand, start, step_rot = scratch[0], scratch[1], scratch[2]
    for _z in range(zooms):
        centre = best
        first = centre - width
        delta = 2.0 * width / (zoom_points - 1)
        _atom(amp_k, phase_k, first, start)
        _atom(np.ones(e), phase_k, delta, step_rot)
        for i in range(e):
            cand[i] = start[i]
        for q in range(zoom_points):
            y = first + q * delta
            if 0.0 <= y <= length and _spaced(x_k, j, y, spacing):
                bc = 0j
                be = 0j
                for i in range(e):
                    bc += cand[i].conjugate() * u_k[i, 0]
                    be += cand[i].conjugate() * u_k[i, 1]
                v = _value(cand, bc, be, base, base_k, consts, *model)
                if v > best_value:
                    best, best_value = y, v
            for i in range(e):
                cand[i] *= step_rot[i]
        width = delta
    return best, best_value


@njit(cache=True)
def _spaced(xk, j, y, spacing):
    for i in range(len(xk)):
        if i != j and abs(y - xk[i]) < spacing - 1e-12:
            return False
    return True


@njit(cache=True)
def _value(bb, beta_c, beta_e, base, base_k, consts, nodes, user, w0, w1, to_nats, to_energy, per_unit, rho,
           energy_scale, energy_only):
    """The model's value with the moving antenna's atom ``bb`` and ``beta = bb^H u``."""
    pc0, ue_be, ue_bk, q_cc, q_ee, q_kk, q_ke, gain_sum, user_gram = consts
    t_c = 0j
    t_e = 0j
    t_k = 0j
    for i in range(nodes):
        t_c += base[i, 0].conjugate() * bb[i]
        t_e += base[i, 1].conjugate() * bb[i]
        t_k += base_k[i].conjugate() * bb[i]
    if energy_only:
        energy = q_ee + 2.0 * (beta_e * t_e).real + _abs2(beta_e) * gain_sum
        power = (ue_be + _abs2(beta_e)).real
        return energy_scale * energy / max(power, 1e-300)
    lift = _abs2(beta_c)
    power_c = max(pc0 + lift, 1e-300)
    energy_c = q_cc + 2.0 * (beta_c * t_c).real + lift * gain_sum
    b_c = bb[user]
    at_user = _abs2(base[user, 0] + b_c * beta_c)
    alpha = (base[user, 1] + b_c * beta_e) / user_gram
    gamma = beta_e - alpha * b_c.conjugate()
    energy_e = (q_ee - 2.0 * (alpha * q_ke.conjugate()).real + _abs2(alpha) * q_kk
                + 2.0 * (gamma * (t_e - alpha.conjugate() * t_k)).real + _abs2(gamma) * gain_sum)
    power_e = (ue_be + _abs2(beta_e)).real - (alpha * (ue_bk + (beta_e * b_c).conjugate())).real
    on = power_e > 1e-30 * power_c
    cap = 1.0
    for i in range(w0, w1):
        leak = per_unit * _abs2(base[i, 0] + bb[i] * beta_c) / power_c
        mask = 0.0
        if on:
            mask = per_unit * _abs2(base[i, 1] - alpha * base_k[i] + bb[i] * gamma) / power_e
        c = rho * (mask + 1.0) / max(leak + rho * mask, 1e-300)
        if c < cap:
            cap = c
    e_e = to_energy * energy_e / power_e if on else 0.0
    _, value = split_value(to_energy * energy_c / power_c, e_e, per_unit * at_user / power_c, cap)
    return value / to_nats
