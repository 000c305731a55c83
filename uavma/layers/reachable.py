"""The arrival projection's geometry (SPEC §10): the closest velocity whose next way-point stays in
reach of the destination, inside the area and within the speed limit.  Pure functions over NumPy
arrays or torch tensors; :mod:`uavma.layers.feasible` uses and re-exports them."""

from __future__ import annotations

from typing import Any, NamedTuple

import numpy as np

from uavma.model._array import component, const, namespace, stack_last
from uavma.model.propulsion import onto_speed_disc, speed_squared

__all__ = ["project_velocity_reachable"]

Array = Any


class _Plane(NamedTuple):
    """One slot's projection problem in the plane, coordinate by coordinate (...,): the way-point
    ``(px, py)`` to move, the UAV ``(ux, uy)`` and its reach ``r1``, the destination ``(dx, dy)`` and
    its reach ``r2``, and the box ``[lox, hix] x [loy, hiy]``."""

    px: Array
    py: Array
    ux: Array
    uy: Array
    dx: Array
    dy: Array
    r1: Array
    r2: Array
    lox: Array
    loy: Array
    hix: Array
    hiy: Array


def project_velocity_reachable(
    velocity: Array,
    uav_xy: Array,
    destination: Array,
    reach_radius: Array,
    max_speed: float,
    slot_duration: float,
    lo: Array,
    hi: Array,
    xp: Any = None,
) -> Array:
    """Closest velocity to ``velocity`` (..., 2) with ``||v|| <= max_speed``, the next way-point
    ``p = q + v delta`` inside the box ``[lo, hi]`` and ``||p - destination|| <= reach_radius`` (...,).

    The set is the intersection of two discs and a box (convex).  In the plane, the closest point
    of such an intersection is the point itself, the projection onto one of the sets, or a point
    where two of the boundaries cross (two active constraints suffice in 2-D, by Carathéodory's
    theorem on the normal cone).  All 29 such candidates (and full speed towards the destination)
    are formed in closed form (:func:`_candidates`) and the closest feasible one is taken
    (:func:`_closest_feasible`); when the set is empty (the destination was already out of reach),
    the least violating candidate.  Batched over leading axes; NumPy or torch.
    """
    xp = namespace(xp, velocity)
    delta = slot_duration
    p = uav_xy + velocity * delta
    step = max_speed * delta
    lo_, hi_ = const(xp, np.asarray(lo, dtype=np.float64), p), const(xp, np.asarray(hi, dtype=np.float64), p)
    dest = const(xp, np.asarray(destination, dtype=np.float64), p) + xp.zeros_like(p)
    r2 = reach_radius + xp.zeros_like(p[..., 0])
    # the plane's two coordinates as separate arrays: a reduction over an axis of length 2 runs a
    # strided loop per element, and x * x + y * y is the number it gives
    # (NumPy scalars for one sample: the single environment's path)
    px, py, ux, uy, dx, dy = (component(a, k) for a in (p, uav_xy, dest) for k in (0, 1))
    lox, loy, hix, hiy = lo_[0], lo_[1], hi_[0], hi_[1]
    inside = (
        (_hypot(px - dx, py - dy, xp) <= r2)
        & (px >= lox)
        & (px <= hix)
        & (py >= loy)
        & (py <= hiy)
        & (speed_squared(velocity) <= max_speed**2)
    )
    if bool(xp.all(inside)):  # the common case, and exactly the identity
        return velocity
    if velocity.ndim == 2 and bool(xp.any(inside)):  # a batch: search only where the velocity must move
        out = xp.asarray(velocity, copy=True)
        outside = ~inside
        out[outside] = project_velocity_reachable(
            velocity[outside], uav_xy[outside], destination, r2[outside], max_speed, slot_duration, lo, hi, xp
        )
        return out
    plane = _Plane(px, py, ux, uy, dx, dy, step + xp.zeros_like(r2), r2, lox, loy, hix, hiy)
    cand_x, cand_y, bad = _candidates(plane, xp)
    scale = max(step, float(np.max(np.asarray(hi, dtype=np.float64) - np.asarray(lo, dtype=np.float64))))
    chosen_x, chosen_y = _closest_feasible(plane, cand_x, cand_y, bad, scale, xp)
    # exact speed limit (the candidates meet it up to rounding)
    return onto_speed_disc(stack_last([chosen_x - ux, chosen_y - uy], xp) / delta, max_speed, xp)


def _candidates(s: _Plane, xp: Any) -> tuple[Array, Array, Array]:
    """The candidate way-points (..., K) of the projection and where they are undefined (the
    crossings of concentric circles): the point itself, its projections onto each disc and
    half-plane, the crossings of every two boundaries and the box's corners."""
    px, py, ux, uy, dx, dy, r1, r2, lox, loy, hix, hiy = s
    full = lambda value: value + 0 * px  # noqa: E731  a constant coordinate, broadcast like px
    # the last of the first four is not a KKT point but the best try when the set is empty:
    # full speed towards the destination
    xs, ys = [px], [py]
    for (x, y), (cx, cy), radius in (((px, py), (ux, uy), r1), ((px, py), (dx, dy), r2), ((dx, dy), (ux, uy), r1)):
        x, y = _onto_disc(x, y, cx, cy, radius, xp)
        xs.append(x)
        ys.append(y)
    for bound in (lox, hix):  # single half-planes x >= lo, x <= hi, y >= lo, y <= hi
        xs.append(full(bound))
        ys.append(py)
    for bound in (loy, hiy):
        xs.append(px)
        ys.append(full(bound))
    (x1, y1), (x2, y2), concentric = _circle_circle(ux, uy, r1, dx, dy, r2, xp)
    crossing = len(xs)  # where the circles' crossings go: the only candidates that can be undefined
    xs += [x1, x2]
    ys += [y1, y2]
    for cx, cy, radius in ((ux, uy, r1), (dx, dy, r2)):
        for x, y in _circle_lines(cx, cy, radius, lox, loy, hix, hiy, xp):
            xs.append(x)
            ys.append(y)
    for x in (lox, hix):
        for y in (loy, hiy):
            xs.append(full(x))
            ys.append(full(y))
    cand_x, cand_y = stack_last(xs, xp), stack_last(ys, xp)  # (..., K)
    bad = xp.zeros_like(cand_x, dtype=xp.bool)
    bad[..., crossing : crossing + 2] = concentric[..., None]
    return cand_x, cand_y, bad


def _closest_feasible(s: _Plane, cand_x: Array, cand_y: Array, bad: Array, scale: float,
                      xp: Any) -> tuple[Array, Array]:
    """The candidate closest to the way-point among those that violate no constraint by more than
    ``1e-9 scale`` m (else the least violating one), clipped into the box."""
    px, py, ux, uy, dx, dy, r1, r2, lox, loy, hix, hiy = s
    violation = xp.maximum(
        xp.maximum(
            _hypot(cand_x - ux[..., None], cand_y - uy[..., None], xp) - r1[..., None],
            _hypot(cand_x - dx[..., None], cand_y - dy[..., None], xp) - r2[..., None],
        ),
        xp.maximum(xp.maximum(lox - cand_x, loy - cand_y), xp.maximum(cand_x - hix, cand_y - hiy)),
    )
    violation = xp.where(bad | xp.isnan(violation), xp.inf, violation)
    gap_x, gap_y = cand_x - px[..., None], cand_y - py[..., None]
    distance_sq = gap_x * gap_x + gap_y * gap_y
    key = xp.where(violation <= 1e-9 * scale, distance_sq, 1e30 * (1.0 + xp.maximum(violation, 0.0)))
    pick = xp.astype(xp.arange(cand_x.shape[-1]) == xp.argmin(key, axis=-1)[..., None], cand_x.dtype)
    chosen_x = xp.minimum(xp.maximum((cand_x * pick).sum(-1), lox), hix)
    chosen_y = xp.minimum(xp.maximum((cand_y * pick).sum(-1), loy), hiy)
    return chosen_x, chosen_y


def _hypot(x: Array, y: Array, xp: Any) -> Array:
    """``||(x, y)||`` as ``sqrt(x * x + y * y)`` (not ``xp.hypot``, which rounds differently)."""
    return xp.sqrt(x * x + y * y)


def _onto_disc(x: Array, y: Array, cx: Array, cy: Array, radius: Array, xp: Any) -> tuple[Array, Array]:
    """The point ``(x, y)`` projected onto the disc of ``radius`` about ``(cx, cy)``."""
    ox, oy = x - cx, y - cy
    length = _hypot(ox, oy, xp)
    scale = xp.where(length > radius, radius / xp.maximum(length, 1e-300), 1.0)
    return cx + ox * scale, cy + oy * scale


def _circle_circle(
    x1: Array, y1: Array, r1: Array, x2: Array, y2: Array, r2: Array, xp: Any
) -> tuple[tuple[Array, Array], tuple[Array, Array], Array]:
    """The two crossing points of two circles and where they are undefined (concentric circles).

    Where the circles do not cross (or rounding says so for touching ones), both points fall on the
    line of centres at ``a`` from the first centre; the violation check of the caller then judges them.
    """
    ox, oy = x2 - x1, y2 - y1
    dist = _hypot(ox, oy, xp)
    safe = xp.maximum(dist, 1e-300)
    a = (r1 * r1 - r2 * r2 + dist * dist) / (2.0 * safe)
    concentric = dist <= 1e-12 * (r1 + r2)
    a = xp.where(concentric, 0.0, a)
    h = xp.sqrt(xp.maximum(r1 * r1 - a * a, 0.0))
    ux, uy = ox / safe, oy / safe
    perp_x, perp_y = -uy, ux
    base_x, base_y = x1 + a * ux, y1 + a * uy
    return (base_x + h * perp_x, base_y + h * perp_y), (base_x - h * perp_x, base_y - h * perp_y), concentric


def _circle_lines(
    cx: Array, cy: Array, radius: Array, lox: Array, loy: Array, hix: Array, hiy: Array, xp: Any
) -> list[tuple[Array, Array]]:
    """Crossing points of a circle with the four lines x = lo_x, x = hi_x, y = lo_y, y = hi_y."""
    out = []
    # a line that misses the circle gives its foot point, which the caller's check judges
    for bound in (lox, hix):
        off = bound - cx
        rest = xp.sqrt(xp.maximum(radius * radius - off * off, 0.0))
        out += [(bound + 0 * cy, cy + rest), (bound + 0 * cy, cy - rest)]
    for bound in (loy, hiy):
        off = bound - cy
        rest = xp.sqrt(xp.maximum(radius * radius - off * off, 0.0))
        out += [(cx + rest, bound + 0 * cx), (cx - rest, bound + 0 * cx)]
    return out
