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

from uavma._jit import njit
from uavma.solvers._beam_kernel import atom_channel, solve_checked
from uavma.solvers._disc_kernel import disc_scratch, solve_disc
from uavma.solvers._split import split_value

#: Every function here: compiled on first use, cached on disk; the search's inner helpers are
#: inlined into their callers (a call passing arrays costs reference counting at every call).
_kernel = njit(cache=True)
_inner = njit(cache=True, inline="always")


@_inner
def _abs2(z):
    return z.real * z.real + z.imag * z.imag


@_kernel
def position_tables(amp, phase, search):
    """What the model search of every array at one position shares: the real and imaginary parts
    (E, G) of the grid's atoms, and per zoom round r the rotations (E, zoom_points) that take the
    best position's atom to each of the round's candidates (no sin or cos in the search)."""
    spacing, length, grid, zooms, zoom_points = search
    e = amp.shape[0]
    bgr, bgi = np.empty((e, grid)), np.empty((e, grid))
    for q in range(grid):
        y = length * (q / (grid - 1))
        for i in range(e):
            a = phase[i] * y
            bgr[i, q], bgi[i, q] = amp[i] * math.cos(a), -amp[i] * math.sin(a)
    rot = np.empty((max(zooms, 1), e, zoom_points), np.complex128)
    width = length / (grid - 1)
    for r in range(zooms):
        delta = 2.0 * width / (zoom_points - 1)
        for i in range(e):
            for q in range(zoom_points):  # atom(best - width + q delta) = atom(best) e^{j phase (width - q delta)}
                a = phase[i] * (width - q * delta)
                rot[r, i, q] = complex(math.cos(a), math.sin(a))
        width = delta
    return bgr, bgi, rot


@_kernel
def search_scratch(e, n, grid, zoom_points):
    """The work arrays of :func:`search_row` for E atoms, N antennas, a grid of ``grid`` points and
    zooms of ``zoom_points``: ``(b, beta, betag, s, kcol, base, base_k, work, profile, zr, zi, zbeta,
    zvalue, centre, gr, gi, gbeta, gvalue, index)``."""
    q = max(grid, zoom_points)
    return (np.empty((n, e), np.complex128), np.empty((n, 2), np.complex128), np.empty((4, grid)),
            np.empty((e, 2), np.complex128), np.empty(e, np.complex128), np.empty((e, 2), np.complex128),
            np.empty(e, np.complex128), np.empty((12, q)), np.empty(grid), np.empty((e, zoom_points)),
            np.empty((e, zoom_points)), np.empty((4, zoom_points)), np.empty(zoom_points), np.empty(e, np.complex128),
            np.empty((e, grid)), np.empty((e, grid)), np.empty((4, grid)), np.empty(grid), np.empty(grid, np.int64))


@_inner
def _setup(tables, h, u, model, scratch):
    """The atoms of the array (the channels ``h`` conjugated), their and the grid's products with both
    beams, the beams' sums over the array and the user's column; returns the model's constants
    ``(gain_sum, user_gram)``."""
    b, beta, betag, s, kcol = scratch[0], scratch[1], scratch[2], scratch[3], scratch[4]
    bgr, bgi = tables[0], tables[1]
    nodes, user = model[0], model[1]
    e, n = h.shape
    grid = bgr.shape[1]
    gain_sum = 0.0
    for i in range(nodes):
        gain_sum += _abs2(h[i, 0])
    for j in range(n):
        for i in range(e):
            b[j, i] = h[i, j].conjugate()
        _beam_products(b[j], u, beta[j])
    for r in range(4):
        for q in range(grid):
            betag[r, q] = 0.0
    for i in range(e):  # beta = atom^H u: conj(atom) = (ar - j ai)
        ucr, uci, uer, uei = u[i, 0].real, u[i, 0].imag, u[i, 1].real, u[i, 1].imag
        for q in range(grid):
            xr, xi = bgr[i, q], bgi[i, q]
            betag[0, q] += xr * ucr + xi * uci
            betag[1, q] += xr * uci - xi * ucr
            betag[2, q] += xr * uer + xi * uei
            betag[3, q] += xr * uei - xi * uer
    for i in range(e):
        kcol[i] = 0j
        for r in range(2):
            s[i, r] = 0j
        for j in range(n):
            for r in range(2):
                s[i, r] += b[j, i] * beta[j, r]
            kcol[i] += b[j, i] * b[j, user].conjugate()
    return gain_sum, n * _abs2(h[user, 0])


@_inner
def _current(j, consts, model, scratch):
    """The model's value with antenna j where it is."""
    b, beta, base, base_k, work, zr, zi, zbeta, zvalue = (scratch[0], scratch[1], scratch[5], scratch[6], scratch[7],
                                                          scratch[9], scratch[10], scratch[11], scratch[12])
    for i in range(b.shape[1]):
        zr[i, 0], zi[i, 0] = b[j, i].real, b[j, i].imag
    zbeta[0, 0], zbeta[1, 0] = beta[j, 0].real, beta[j, 0].imag
    zbeta[2, 0], zbeta[3, 0] = beta[j, 1].real, beta[j, 1].imag
    _values(zr, zi, zbeta[0], zbeta[1], zbeta[2], zbeta[3], 1, base, base_k, consts, model, work, zvalue)
    return zvalue[0]


@_inner
def _scan(tables, x, j, consts, model, search, scratch):
    """The model with antenna j at every grid point (into ``profile``, -inf where too close to
    another antenna; only the allowed points are evaluated, gathered into one block); returns the
    best grid point (-1 if none is allowed)."""
    betag, base, base_k, work, profile, gr, gi, gbeta, gvalue, index = (scratch[2], scratch[5], scratch[6], scratch[7],
                                                                        scratch[8], scratch[14], scratch[15],
                                                                        scratch[16], scratch[17], scratch[18])
    bgr, bgi = tables[0], tables[1]
    spacing, length, grid = search[0], search[1], search[2]
    e = bgr.shape[0]
    count = 0
    for q in range(grid):
        profile[q] = -np.inf
        if _spaced(x, j, length * (q / (grid - 1)), spacing):
            index[count] = q
            count += 1
    for k in range(count):
        q = index[k]
        for r in range(4):
            gbeta[r, k] = betag[r, q]
    for i in range(e):
        for k in range(count):
            gr[i, k], gi[i, k] = bgr[i, index[k]], bgi[i, index[k]]
    _values(gr, gi, gbeta[0], gbeta[1], gbeta[2], gbeta[3], count, base, base_k, consts, model, work, gvalue)
    best_q, best_value = -1, -np.inf
    for k in range(count):
        profile[index[k]] = gvalue[k]
        if gvalue[k] > best_value:
            best_q, best_value = index[k], gvalue[k]
    return best_q


@_kernel
def search_row(tables, h, u, x, model, search, sweeps, scratch):
    """Coordinate search of the model for one array ``x`` (N,) (moved in place), ``sweeps`` passes over
    the antennas: ``tables`` the position's (:func:`position_tables`), ``h`` (E, N) the channels of the
    atoms at ``x``, ``u`` (E, 2) the beams' coefficients.  ``model``: ``(nodes, user, w0, w1, to_energy,
    per_unit, rho, energy_scale, energy_only)``, entities ``[0, nodes)`` the IoT nodes, ``user`` the
    covert user and ``[w0, w1)`` the Warden's directions; ``search``: ``(spacing, length, grid, zooms,
    zoom_points)``; ``scratch`` from :func:`search_scratch`.  Returns the model's value at the new array
    (its last antenna's; -inf without sweeps)."""
    b, beta, s, kcol, base, base_k, profile, centre = (scratch[0], scratch[1], scratch[3], scratch[4], scratch[5],
                                                       scratch[6], scratch[8], scratch[13])
    bgr, bgi = tables[0], tables[1]
    nodes, user = model[0], model[1]
    length, grid = search[1], search[2]
    e, n = h.shape
    gain_sum, user_gram = _setup(tables, h, u, model, scratch)
    current = -np.inf
    for sweep in range(sweeps):
        for j in range(n):
            consts = _leave_out(u, b, beta, s, kcol, j, nodes, user, base, base_k, gain_sum, user_gram)
            if sweep == 0 and j == 0:  # the model's value at the array, whichever antenna is left out
                current = _current(j, consts, model, scratch)
            best_q = _scan(tables, x, j, consts, model, search, scratch)
            best, best_value = x[j], -np.inf
            if best_q >= 0:
                best, best_value = length * (best_q / (grid - 1)), profile[best_q]
                for i in range(e):
                    centre[i] = complex(bgr[i, best_q], bgi[i, best_q])
            else:
                for i in range(e):
                    centre[i] = b[j, i]
            best, best_value = _zoom(tables, u, x, j, best, best_value, consts, model, search, scratch)
            if best_value > current:
                x[j] = best
                _move(u, j, centre, scratch, user)
                current = best_value
    return current


@_inner
def _move(u, j, atom, scratch, user):
    """Antenna j's atom becomes ``atom``: its beam products and the sums (from the leave-out parts)."""
    b, beta, s, kcol, base, base_k = scratch[0], scratch[1], scratch[3], scratch[4], scratch[5], scratch[6]
    e = atom.shape[0]
    for i in range(e):
        b[j, i] = atom[i]
    _beam_products(b[j], u, beta[j])
    for i in range(e):
        for r in range(2):
            s[i, r] = base[i, r] + b[j, i] * beta[j, r]
        kcol[i] = base_k[i] + b[j, i] * b[j, user].conjugate()


@_kernel
def probe_row(tables, h, u, x, model, search, probes, scratch, found):
    """The model's best alternatives for each antenna, to be solved exactly: for antenna j, the
    ``probes`` highest local maxima of the model along j's grid (refined by the zoom) that lie more
    than a grid step from x_j, into ``found`` (N, probes) (NaN where there are fewer); the model
    under-rates moves whose beams would change much, which the exact solve then sees."""
    b, beta, s, kcol, base, base_k, profile, centre = (scratch[0], scratch[1], scratch[3], scratch[4], scratch[5],
                                                       scratch[6], scratch[8], scratch[13])
    bgr, bgi = tables[0], tables[1]
    nodes, user = model[0], model[1]
    length, grid = search[1], search[2]
    e, n = h.shape
    step = length / (grid - 1)
    gain_sum, user_gram = _setup(tables, h, u, model, scratch)
    peaks = np.empty(grid, np.int64)
    for j in range(n):
        consts = _leave_out(u, b, beta, s, kcol, j, nodes, user, base, base_k, gain_sum, user_gram)
        _scan(tables, x, j, consts, model, search, scratch)
        # the local maxima of the profile, away from x_j; then the highest ``probes`` of them
        count = 0
        for q in range(grid):
            v = profile[q]
            if v > -np.inf and abs(step * q - x[j]) > step and (q == 0 or v >= profile[q - 1]) and (
                    q == grid - 1 or v >= profile[q + 1]):
                peaks[count] = q
                count += 1
        for k in range(probes):
            found[j, k] = np.nan
            pick = -1
            for c in range(count):
                if peaks[c] >= 0 and (pick < 0 or profile[peaks[c]] > profile[peaks[pick]]):
                    pick = c
            if pick < 0:
                continue
            q = peaks[pick]
            peaks[pick] = -1
            for i in range(e):
                centre[i] = complex(bgr[i, q], bgi[i, q])
            found[j, k] = _zoom(tables, u, x, j, step * q, profile[q], consts, model, search, scratch)[0]


@_inner
def _beam_products(atom, u_k, out):
    """``out[r] = atom^H u_k[:, r]`` for both beams."""
    for r in range(2):
        acc = 0j
        for i in range(atom.shape[0]):
            acc += atom[i].conjugate() * u_k[i, r]
        out[r] = acc


@_inner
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
    return (pc0, ue_be, ue_bk, q_cc, q_ee, q_kk, q_ke, gain_sum, 1.0 / user_gram)


@_inner
def _zoom(tables, u, x, j, best, best_value, consts, model, search, scratch):
    """Refine antenna j's best grid position ``zooms`` times on ``zoom_points`` around it; the best
    position's atom is kept in ``centre``."""
    rot = tables[2]
    base, base_k, work, zr, zi, zbeta, zvalue, centre = (scratch[5], scratch[6], scratch[7], scratch[9], scratch[10],
                                                         scratch[11], scratch[12], scratch[13])
    spacing, length, grid, zooms, zoom_points = search
    e = u.shape[0]
    width = length / (grid - 1)
    for r in range(zooms):
        first = best - width
        delta = 2.0 * width / (zoom_points - 1)
        for q in range(4):
            for k in range(zoom_points):
                zbeta[q, k] = 0.0
        for i in range(e):
            cr, ci = centre[i].real, centre[i].imag
            ucr, uci, uer, uei = u[i, 0].real, u[i, 0].imag, u[i, 1].real, u[i, 1].imag
            for k in range(zoom_points):
                rr, ri = rot[r, i, k].real, rot[r, i, k].imag
                xr, xi = cr * rr - ci * ri, cr * ri + ci * rr
                zr[i, k], zi[i, k] = xr, xi
                zbeta[0, k] += xr * ucr + xi * uci
                zbeta[1, k] += xr * uci - xi * ucr
                zbeta[2, k] += xr * uer + xi * uei
                zbeta[3, k] += xr * uei - xi * uer
        _values(zr, zi, zbeta[0], zbeta[1], zbeta[2], zbeta[3], zoom_points, base, base_k, consts, model, work, zvalue)
        found = -1
        for k in range(zoom_points):
            y = first + k * delta
            if 0.0 <= y <= length and _spaced(x, j, y, spacing) and zvalue[k] > best_value:
                best, best_value, found = y, zvalue[k], k
        if found >= 0:
            for i in range(e):
                centre[i] = complex(zr[i, found], zi[i, found])
        width = delta
    return best, best_value


@_inner
def _spaced(xk, j, y, spacing):
    for i in range(len(xk)):
        if i != j and abs(y - xk[i]) < spacing - 1e-12:
            return False
    return True


@_inner
def _values(ar, ai, bcr, bci, ber, bei, count, base, base_k, consts, model, work, out):
    """The model's value (nats) with the moving antenna at each of ``count`` candidates: their atoms'
    real and imaginary parts ``ar, ai`` (E, Q) and their products with both beams ``bc, be``
    (``beta = atom^H u``), into ``out`` (Q,).  Plain real arithmetic in loops over the candidates
    (the compiler vectorizes them); ``work`` (12, Q) scratch."""
    nodes, user, w0, w1, to_energy, per_unit, rho, energy_scale, energy_only = model
    pc0, ue_be, ue_bk, q_cc, q_ee, q_kk, q_ke, gain_sum, inv_ug = consts
    tcr, tci, ter, tei, tkr, tki, inv_c, inv_e, alr, ali, gar, gai = (work[0], work[1], work[2], work[3], work[4],
                                                                      work[5], work[6], work[7], work[8], work[9],
                                                                      work[10], work[11])
    for q in range(count):
        tcr[q] = tci[q] = ter[q] = tei[q] = tkr[q] = tki[q] = 0.0
    for i in range(nodes):  # t = base^H atom over the nodes, for both beams' and the user's column
        c0r, c0i = base[i, 0].real, base[i, 0].imag
        c1r, c1i = base[i, 1].real, base[i, 1].imag
        kr, ki = base_k[i].real, base_k[i].imag
        xr, xi = ar[i], ai[i]
        for q in range(count):
            tcr[q] += c0r * xr[q] + c0i * xi[q]
            tci[q] += c0r * xi[q] - c0i * xr[q]
            ter[q] += c1r * xr[q] + c1i * xi[q]
            tei[q] += c1r * xi[q] - c1i * xr[q]
            tkr[q] += kr * xr[q] + ki * xi[q]
            tki[q] += kr * xi[q] - ki * xr[q]
    if energy_only:
        for q in range(count):
            energy = q_ee + 2.0 * (ber[q] * ter[q] - bei[q] * tei[q]) + (ber[q] * ber[q] + bei[q] * bei[q]) * gain_sum
            power = ue_be.real + ber[q] * ber[q] + bei[q] * bei[q]
            out[q] = energy_scale * energy / max(power, 1e-300)
        return
    u0r, u0i = base[user, 0].real, base[user, 0].imag
    u1r, u1i = base[user, 1].real, base[user, 1].imag
    keer, keei = q_ke.real, q_ke.imag
    ur, ui = ar[user], ai[user]
    for q in range(count):
        lift = bcr[q] * bcr[q] + bci[q] * bci[q]
        ic = 1.0 / max(pc0 + lift, 1e-300)
        energy_c = q_cc + 2.0 * (bcr[q] * tcr[q] - bci[q] * tci[q]) + lift * gain_sum
        # at the user: base_u0 + b_u beta_c
        atr = u0r + ur[q] * bcr[q] - ui[q] * bci[q]
        ati = u0i + ur[q] * bci[q] + ui[q] * bcr[q]
        # alpha = (base_u1 + b_u beta_e) / user_gram, gamma = beta_e - alpha conj(b_u)
        a_r = (u1r + ur[q] * ber[q] - ui[q] * bei[q]) * inv_ug
        a_i = (u1i + ur[q] * bei[q] + ui[q] * ber[q]) * inv_ug
        g_r = ber[q] - (a_r * ur[q] + a_i * ui[q])
        g_i = bei[q] - (a_i * ur[q] - a_r * ui[q])
        # t_e - conj(alpha) t_k
        dr = ter[q] - (a_r * tkr[q] + a_i * tki[q])
        di = tei[q] - (a_r * tki[q] - a_i * tkr[q])
        energy_e = (q_ee - 2.0 * (a_r * keer + a_i * keei) + (a_r * a_r + a_i * a_i) * q_kk
                    + 2.0 * (g_r * dr - g_i * di) + (g_r * g_r + g_i * g_i) * gain_sum)
        # ue_bk + conj(beta_e b_u)
        sr = ue_bk.real + (ber[q] * ur[q] - bei[q] * ui[q])
        si = ue_bk.imag - (ber[q] * ui[q] + bei[q] * ur[q])
        power_e = ue_be.real + ber[q] * ber[q] + bei[q] * bei[q] - (a_r * sr - a_i * si)
        ie = 1.0 / power_e if power_e * ic > 1e-30 else 0.0
        inv_c[q], inv_e[q] = ic, ie
        alr[q], ali[q], gar[q], gai[q] = a_r, a_i, g_r, g_i
        tcr[q] = to_energy * energy_c * ic  # reused: e_c
        tci[q] = to_energy * energy_e * ie  # e_e
        ter[q] = per_unit * (atr * atr + ati * ati) * ic  # snr
        tei[q] = 1.0  # the covert cap
    for i in range(w0, w1):
        b0r, b0i = base[i, 0].real, base[i, 0].imag
        b1r, b1i = base[i, 1].real, base[i, 1].imag
        kr, ki = base_k[i].real, base_k[i].imag
        xr, xi = ar[i], ai[i]
        for q in range(count):
            lr = b0r + xr[q] * bcr[q] - xi[q] * bci[q]
            li = b0i + xr[q] * bci[q] + xi[q] * bcr[q]
            leak = per_unit * (lr * lr + li * li) * inv_c[q]
            # base_i1 - alpha base_k_i + atom_i gamma
            mr = b1r - (alr[q] * kr - ali[q] * ki) + (xr[q] * gar[q] - xi[q] * gai[q])
            mi = b1i - (alr[q] * ki + ali[q] * kr) + (xr[q] * gai[q] + xi[q] * gar[q])
            mask = per_unit * (mr * mr + mi * mi) * inv_e[q]
            c = rho * (mask + 1.0) / max(leak + rho * mask, 1e-300)
            tei[q] = min(tei[q], c)
    for q in range(count):
        out[q] = split_value(tcr[q], tci[q], ter[q], tei[q])[1]


@_kernel
def search_rows(amp, phase, u, x, model, search, sweeps):
    """:func:`search_row` for every row k of ``amp, phase`` (K, E), ``u`` (K, E, 2), ``x`` (K, N)."""
    e, n = amp.shape[1], x.shape[1]
    scratch = search_scratch(e, n, search[2], search[4])
    h = np.empty((e, n), np.complex128)
    for k in range(amp.shape[0]):
        atom_channel(amp[k], phase[k], x[k], h)
        search_row(position_tables(amp[k], phase[k], search), h, u[k], x[k], model, search, sweeps, scratch)


@njit(cache=True, error_model="numpy")
def coefficients(h, w_c, w_e, u):
    """The beams' coefficients on the channels ``h`` (E, N): ``u`` (E, 2) with ``h^T u = [w_c, w_e]`` of
    least norm; a tiny ridge keeps ``h^T conj(h)`` invertible where the entities span fewer than N
    directions (fewer entities than antennas, or two at one cosine), where every solved beam lies in
    their span anyway."""
    e, n = h.shape
    gram = np.zeros((n, n), np.complex128)
    trace = 0.0
    for a in range(n):
        for b in range(n):
            for i in range(e):
                gram[a, b] += h[i, a] * h[i, b].conjugate()
        trace += gram[a, a].real
    for a in range(n):
        gram[a, a] += 1e-12 * trace / n
    y = np.empty((n, 2), np.complex128)
    for a in range(n):
        y[a, 0], y[a, 1] = w_c[a], w_e[a]
    _cholesky_solve(gram, y)
    for i in range(e):
        for r in range(2):
            acc = 0j
            for a in range(n):
                acc += h[i, a].conjugate() * y[a, r]
            u[i, r] = acc


@njit(cache=True, error_model="numpy")
def _cholesky_solve(a, y):
    """``y <- a^-1 y`` for a Hermitian positive definite ``a`` (N, N), overwritten by its Cholesky factor."""
    n = a.shape[0]
    for j in range(n):
        d = a[j, j].real
        for k in range(j):
            d -= _abs2(a[j, k])
        d = math.sqrt(d)
        a[j, j] = d
        for i in range(j + 1, n):
            acc = a[i, j]
            for k in range(j):
                acc -= a[i, k] * a[j, k].conjugate()
            a[i, j] = acc / d
    for r in range(y.shape[1]):
        for i in range(n):  # L z = y
            acc = y[i, r]
            for k in range(i):
                acc -= a[i, k] * y[k, r]
            y[i, r] = acc / a[i, i].real
        for i in range(n - 1, -1, -1):  # L^H x = z
            acc = y[i, r]
            for k in range(i + 1, n):
                acc -= a[k, i].conjugate() * y[k, r]
            y[i, r] = acc / a[i, i].real


@njit(cache=True, error_model="numpy")
def _normalized(x):
    """``x`` sorted, shifted to ``x_1 = 0`` (in place)."""
    x.sort()
    first = x[0]
    for i in range(x.shape[0]):
        x[i] -= first


@njit(cache=True, error_model="numpy")
def _exact(amp, phase, x, p, warden, beam_args, disc, h, w_c, w_e, work):
    """The beams of position p's slot at antennas ``x`` (N) into ``w_c, w_e``; returns their value.
    A known Warden: :func:`~uavma.solvers._beam_kernel.solve_checked` (the Warden the atoms' column
    ``warden``); a disc (``disc`` (P, 5) not empty): :func:`~uavma.solvers._disc_kernel.solve_disc`
    on the nodes' and the user's channels (the first ``warden`` atoms; the model's disc directions
    follow them)."""
    if disc.shape[0] == 0:
        return solve_checked(amp, phase, x, warden, beam_args, h, w_c, w_e)[0]
    h_e = work[9]
    atom_channel(amp[:warden], phase[:warden], x, h_e)
    return solve_disc(h_e, x, disc[p], beam_args, w_c, w_e, work)[0]


@njit(cache=True, error_model="numpy")
def _improve(amp, phase, tables, x, w_c, w_e, value, p, warden, beam_args, model_args, search, sweeps, disc, work):
    """One iteration from the array ``x`` with its beams ``w_c, w_e`` and value: the model's coordinate
    search (``sweeps`` passes), then the beams solved exactly at the new array; ``x`` and the beams
    are replaced where that is better.  Returns the new value (the old one where nothing improved)."""
    h, u, moved, new_c, new_e, scratch = work[0], work[1], work[2], work[3], work[4], work[5]
    atom_channel(amp, phase, x, h)
    coefficients(h, w_c, w_e, u)
    moved[:] = x
    search_row(tables, h, u, moved, model_args, search, sweeps, scratch)
    _normalized(moved)
    found = _exact(amp, phase, moved, p, warden, beam_args, disc, h, new_c, new_e, work[6])
    if found > value:
        x[:] = moved
        w_c[:] = new_c
        w_e[:] = new_e
        return found
    return value


@njit(cache=True, error_model="numpy")
def _probe(amp, phase, tables, x, w_c, w_e, value, p, warden, beam_args, model_args, search, probes, disc, work):
    """The exact solve of each antenna's best alternatives (:func:`probe_row`); ``x`` and its beams
    are replaced by the best of them where it is better.  Returns the new value."""
    h, u, moved, new_c, new_e, scratch = work[0], work[1], work[2], work[3], work[4], work[5]
    n = x.shape[0]
    atom_channel(amp, phase, x, h)
    coefficients(h, w_c, w_e, u)
    found = np.empty((n, probes))
    probe_row(tables, h, u, x, model_args, search, probes, scratch, found)
    best_value, best_j, best_y = value, -1, 0.0
    for j in range(n):
        for k in range(probes):
            if found[j, k] != found[j, k]:
                continue
            moved[:] = x
            moved[j] = found[j, k]
            _normalized(moved)
            v = _exact(amp, phase, moved, p, warden, beam_args, disc, h, new_c, new_e, work[6])
            if v > best_value:
                best_value, best_j, best_y = v, j, found[j, k]
    if best_j < 0:
        return value
    x[best_j] = best_y
    _normalized(x)
    return _exact(amp, phase, x, p, warden, beam_args, disc, h, w_c, w_e, work[6])


@njit(cache=True, error_model="numpy")
def _iterate(amp, phase, tables, s, xs, w_c, w_e, value, p, warden, beam_args, model_args, search, iterations, sweeps,
             disc, work):
    """Array ``s``'s iterations until one does not improve it (at most ``iterations``)."""
    for _ in range(iterations):
        found = _improve(amp, phase, tables, xs[s], w_c[s], w_e[s], value[s], p, warden, beam_args, model_args, search,
                         sweeps, disc, work)
        if not found > value[s]:
            break
        value[s] = found


@njit(cache=True, error_model="numpy")
def solve_positions(amp, phase, starts, warden, beam_args, model_args, search, schedule, disc, out_x, out_c, out_e,
                    out_value):
    """The antennas and beams of every position p (atoms ``amp, phase`` (P, E); a known Warden in column
    ``warden``, or, with ``disc`` (P, 5) not empty, the Warden's disc, the model's directions across it
    from column ``warden`` on): the beams at every start array (S, N), one iteration from each, then
    the best ``keep`` iterated until an iteration does not improve them (at most ``iterations``), the
    best ``probe_keep`` of them probed (:func:`_probe`) and iterated again while that improves them
    (at most ``probe_rounds``); the best array.  ``schedule``: ``(keep, iterations, sweeps,
    first_sweeps, probes, probe_keep, probe_rounds)``."""
    keep, iterations, sweeps, first_sweeps, probes, probe_keep, probe_rounds = schedule
    p_count, e = amp.shape
    s_count, n = starts.shape
    xs, w_c, w_e, value = np.empty((s_count, n)), np.empty((s_count, n), np.complex128), \
        np.empty((s_count, n), np.complex128), np.empty(s_count)
    exact_work = disc_scratch(n) + (np.empty((warden, n), np.complex128),)
    work = (np.empty((e, n), np.complex128), np.empty((e, 2), np.complex128), np.empty(n), np.empty(n, np.complex128),
            np.empty(n, np.complex128), search_scratch(e, n, search[2], search[4]), exact_work)
    h = work[0]
    for p in range(p_count):
        a, ph = amp[p], phase[p]
        for s in range(s_count):
            xs[s] = starts[s]
            value[s] = _exact(a, ph, xs[s], p, warden, beam_args, disc, h, w_c[s], w_e[s], exact_work)
        best = 0
        if n > 1:
            tables = position_tables(a, ph, search)
            for s in range(s_count):
                value[s] = _improve(a, ph, tables, xs[s], w_c[s], w_e[s], value[s], p, warden, beam_args, model_args,
                                    search, first_sweeps, disc, work)
            order = np.argsort(-value, kind="mergesort")[:keep]
            for s in order:
                _iterate(a, ph, tables, s, xs, w_c, w_e, value, p, warden, beam_args, model_args, search, iterations,
                         sweeps, disc, work)
            if probes > 0:
                ranked = order[np.argsort(-value[order], kind="mergesort")][:probe_keep]
                for s in ranked:
                    for _ in range(probe_rounds):
                        found = _probe(a, ph, tables, xs[s], w_c[s], w_e[s], value[s], p, warden, beam_args,
                                       model_args, search, probes, disc, work)
                        if not found > value[s]:
                            break
                        value[s] = found
                        _iterate(a, ph, tables, s, xs, w_c, w_e, value, p, warden, beam_args, model_args, search,
                                 iterations, sweeps, disc, work)
            best = order[0]
            for s in order:
                if value[s] > value[best]:
                    best = s
        out_x[p], out_c[p], out_e[p], out_value[p] = xs[best], w_c[best], w_e[best], value[best]
