"""The closed-form power split of two fixed beam directions (docs/beams.md, method step 3), compiled:
one scalar function, called by the slot solver's kernel and, through a NumPy gufunc, by
:func:`uavma.solvers._beam_families.power_split`."""

from __future__ import annotations

import math

from uavma._jit import guvectorize, njit


@njit(cache=True, error_model="numpy")
def split_at(e_c: float, e_e: float, snr: float, p: float) -> float:
    """The value ``p e_c + (1 - p) e_e + ln(1 + p snr)`` of the covert share ``p``."""
    return p * e_c + (1.0 - p) * e_e + math.log1p(p * snr)


@njit(cache=True, error_model="numpy")
def split_value(e_c: float, e_e: float, snr: float, cap: float) -> tuple[float, float]:
    """The best covert share ``p`` in ``[0, cap]`` and its value ``p e_c + (1 - p) e_e + ln(1 + p snr)``,
    with NumPy's semantics of ``clip(where(gap > 0, 1/gap - 1/snr, inf), 0, cap)`` (NaN propagates)."""
    gap = e_e - e_c
    stationary = 1.0 / gap - 1.0 / snr if gap > 0.0 else math.inf
    p = stationary if (stationary != stationary or stationary > 0.0) else 0.0
    if p == p and (cap != cap or p > cap):
        p = cap
    return p, split_at(e_c, e_e, snr, p)


@guvectorize(["void(f8, f8, f8, f8, f8[:], f8[:])"], "(),(),(),()->(),()", cache=True)
def split_ufunc(e_c, e_e, snr, cap, share, value):  # pragma: no cover - compiled
    share[0], value[0] = split_value(e_c, e_e, snr, cap)
