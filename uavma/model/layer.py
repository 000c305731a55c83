"""The feasible action layer (``action.layer: feasible``, SPEC §10; docs/action-layer.md).

After the paper's projection (:mod:`uavma.model.projection`), three exact closed-form Euclidean
projections -- interference, covert, arrival -- make every slot covert and every episode arrive,
whatever the action.  Written against the array API like the projection, so the environment,
:func:`feasible_plan` users and the Planner can all use it.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Collection, NamedTuple

import numpy as np

from uavma.model._array import component, const, namespace, stack_last
from uavma.model.config import Config
from uavma.model.physics import SystemModel, max_covert_ratio, onto_speed_disc, speed_squared, steering_vector
from uavma.model.projection import PhysicalAction

__all__ = [
    "FeasibleLayer",
    "LayerMoves",
    "project_onto_slab",
    "project_onto_slabs",
    "project_onto_complement",
    "project_velocity_reachable",
    "feasible_plan",
    "COVERT_MARGIN",
    "ARRIVAL_MARGIN",
    "AREA_MARGIN",
    "LAYER_STEPS",
]

Array = Any

#: The covert projection aims for ``rho <= (1 - COVERT_MARGIN) rho_max``, so that rounding in the
#: physics' own evaluation of rho never flips the covert flag.
COVERT_MARGIN = 1e-6
#: The arrival projection aims for ``||q_T - q_d|| <= (1 - ARRIVAL_MARGIN) arrival_radius``.
ARRIVAL_MARGIN = 1e-6
#: The arrival projection keeps way-points this fraction of the area's larger side inside the
#: area, so that ``q + v delta`` never lands a rounding error outside it (and gets clipped).
AREA_MARGIN = 1e-9
#: Cutting planes of the robust covert projection (warden_radius > 0) before its final scaling.
_EXCHANGE_STEPS = 8
#: The projections of the feasible layer, in the order they apply.
LAYER_STEPS = ("interference", "covert", "arrival")


class LayerMoves(NamedTuple):
    """How far each projection of :class:`FeasibleLayer` moved the action (0 where it did nothing)."""

    covert: Array  # (...,) ||w_c' - w_c||, sqrt(W)
    interference: Array  # (...,) ||w_e' - w_e||, sqrt(W)
    arrival: Array  # (...,) ||v' - v||, m/s


def project_onto_complement(w: Array, a: Array, xp: Any = None) -> Array:
    """Closest point to ``w`` (..., N) with ``a^H w = 0``: ``w - a (a^H w) / ||a||^2``."""
    xp = namespace(xp, w)
    along = (xp.conj(a) * w).sum(-1) / (xp.real(a) ** 2 + xp.imag(a) ** 2).sum(-1)
    return w - along[..., None] * a


def project_onto_slab(w: Array, a: Array, bound: Array, xp: Any = None) -> Array:
    """Closest point to ``w`` (..., N) of the convex set ``{|a^H w| <= bound}``.

    Outside it, only the component along ``a`` shrinks, to modulus ``bound`` (one rank-one
    correction): ``w - (1 - bound/|s|) s a / ||a||^2`` with ``s = a^H w``; identity inside.
    """
    xp = namespace(xp, w)
    s = (xp.conj(a) * w).sum(-1)
    modulus = xp.abs(s)
    # 1 - bound/|s| where |s| > bound, else 0 (the max keeps 0/0 away from the unused branch)
    shrink = xp.where(modulus > bound, 1.0 - bound / xp.maximum(modulus, bound + 1e-300), 0.0)
    return w - (shrink * s / (xp.real(a) ** 2 + xp.imag(a) ** 2).sum(-1))[..., None] * a


def project_onto_slabs(w: Array, a: Array, bound: Array, xp: Any = None, sweeps: int = 50, tol: float = 1e-6) -> Array:
    """Closest point to ``w`` (..., N) of the intersection of the slabs ``{|a_k^H w| <= bound_k}``,
    ``a`` (..., K, N), ``bound`` (..., K): Dykstra's alternating projections (exact slab
    projections, :func:`project_onto_slab`; converges to the closest point of the intersection),
    at most ``sweeps`` sweeps, stopping once every slab holds to ``tol`` (relative).  A last scaling
    ``w <- w min_k(1, bound_k/|a_k^H w|)`` makes the result lie in every slab exactly (the origin is
    in all of them).  Identity on a point inside the intersection.
    """
    xp = namespace(xp, w)
    k = a.shape[-2]
    modulus = xp.abs((xp.conj(a) * w[..., None, :]).sum(-1))
    if bool(xp.all(modulus <= bound)):
        return w
    x = w
    increments = [xp.zeros_like(w) for _ in range(k)]
    for _ in range(sweeps):
        for i in range(k):
            y = x + increments[i]
            x = project_onto_slab(y, a[..., i, :], bound[..., i], xp)
            increments[i] = y - x
        modulus = xp.abs((xp.conj(a) * x[..., None, :]).sum(-1))
        if bool(xp.all(modulus <= bound * (1.0 + tol))):
            break
    scale = xp.min(xp.where(modulus > bound, bound / xp.maximum(modulus, 1e-300), 1.0), axis=-1)
    return x * scale[..., None]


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
    theorem on the normal cone).  All 29 such candidates (and full speed towards the destination) are formed in closed
    form and the closest
    feasible one is taken; when the set is empty (the destination was already out of reach), the
    least violating candidate.  Batched over leading axes; NumPy or torch.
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
    r1 = step + xp.zeros_like(r2)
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
    scale = max(step, float(np.max(np.asarray(hi, dtype=np.float64) - np.asarray(lo, dtype=np.float64))))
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
    # exact speed limit (the candidates meet it up to rounding)
    return onto_speed_disc(stack_last([chosen_x - ux, chosen_y - uy], xp) / delta, max_speed, xp)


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


@dataclass(frozen=True)
class FeasibleLayer:
    """``action.layer: feasible``: after :class:`ActionProjection`, in this order,

    1. interference (``action.null_energy_at_user``): ``w_e`` onto the orthogonal complement of the
       covert user's channel ``h_c``, so the energy beam adds no interference to the covert SINR;
    2. covert: ``w_c`` onto ``{|h_w^H w_c|^2 <= rho_max (1-m) (|h_w^H w_e|^2 + sigma^2)}`` (a slab,
       :func:`project_onto_slab`), with ``h_w`` the Warden's channel at ``q_t`` from this slot's
       antennas and ``w_e`` the (projected) energy beam: every slot is covert;
    3. arrival: the velocity closest to the commanded one from which the destination stays
       reachable in the remaining slots, inside the speed disc and the area
       (:func:`project_velocity_reachable`): every episode ends within the arrival radius.

    Each step is the Euclidean projection onto a convex set (identity on an action inside it), and
    none of them increases ``||w_c||`` or ``||w_e||``, so the power constraint still holds.  The
    booleans ``covert``, ``interference`` and ``arrival`` switch steps off for ablations.
    """

    rho_target: float  # rho_max (1 - COVERT_MARGIN)
    noise_w: float
    wavelength: float
    covert_index: int
    warden_index: int
    max_speed: float
    slot_duration: float
    destination: np.ndarray  # (2,) m
    final_radius: float  # arrival_radius (1 - ARRIVAL_MARGIN), m
    lo: np.ndarray  # (2,) the area shrunk by AREA_MARGIN
    hi: np.ndarray
    covert: bool = True
    interference: bool = True
    arrival: bool = True

    @classmethod
    def from_config(cls, config: Config, steps: Collection[str] | None = None) -> "FeasibleLayer":
        """The layer of ``config``; ``steps`` (a subset of :data:`LAYER_STEPS`) overrides which
        projections apply, for ablations (default: covert and arrival, and interference when
        ``action.null_energy_at_user``)."""
        return cls.from_system(SystemModel.from_config(config), cls.steps_of(config) if steps is None else steps)

    @staticmethod
    def steps_of(config: Config) -> tuple[str, ...]:
        """The projections ``config`` asks for: none under ``action.layer: paper``; under
        ``feasible`` covert and arrival, and interference when ``action.null_energy_at_user``; under
        ``solved`` arrival alone (the solved beams are covert and interference-free by construction)."""
        if config.action.layer == "solved":
            return ("arrival",)
        if config.action.layer != "feasible":
            return ()
        return tuple(step for step in LAYER_STEPS if step != "interference" or config.action.null_energy_at_user)

    @classmethod
    def from_system(cls, system: SystemModel, steps: Collection[str] = LAYER_STEPS) -> "FeasibleLayer":
        if not set(steps) <= set(LAYER_STEPS):
            raise ValueError(f"steps: must be a subset of {', '.join(LAYER_STEPS)}, got {sorted(steps)}")
        x0, x1, y0, y1 = system.area
        margin = AREA_MARGIN * max(x1 - x0, y1 - y0)
        return cls(
            rho_target=max_covert_ratio(system.covertness) * (1.0 - COVERT_MARGIN),
            noise_w=system.noise_w,
            wavelength=system.wavelength,
            covert_index=system.covert_index,
            warden_index=system.warden_index,
            max_speed=system.max_speed,
            slot_duration=system.slot_duration,
            destination=np.asarray(system.destination, dtype=np.float64),
            final_radius=system.arrival_radius * (1.0 - ARRIVAL_MARGIN),
            lo=np.array([x0 + margin, y0 + margin]),
            hi=np.array([x1 - margin, y1 - margin]),
            covert="covert" in steps,
            interference="interference" in steps,
            arrival="arrival" in steps,
        )

    def robust_covert(self, system: Any, uav_xy: Array, antenna_x: Array, w_c: Array, w_e: Array, xp: Any) -> Array:
        """Closest ``w_c`` covert for every Warden position in the disc (``warden_radius > 0``).

        The set is an intersection of infinitely many slabs, one per cosine of the disc (each
        ``{|a(c)^H w_c|^2 <= rho_max (1-m) (|a(c)^H w_e|^2 + sigma^2/g_max)}``, see
        :func:`uavma.model.physics.worst_warden`).  An exchange (cutting-plane) method finds it: locate the
        worst cosine of the current ``w_c``, add its slab, project the original ``w_c`` onto the
        slabs found so far (:func:`project_onto_slabs`), until every position is covert; a final
        scaling of ``w_c`` (rho scales with its square) covers what the iterations left.
        """
        from uavma.model.physics import warden_disc, worst_warden

        g_max, _, _ = warden_disc(system, uav_xy, xp)
        found: list[Array] = []
        out = w_c
        for _ in range(_EXCHANGE_STEPS):
            rho, worst = worst_warden(system, uav_xy, antenna_x, out, w_e, xp)
            if bool(xp.all(rho <= self.rho_target * (1.0 + 1e-9))):
                return out
            found.append(worst)
            views = steering_vector(antenna_x, xp.stack(found, axis=-1), self.wavelength, xp)  # (..., J, N)
            masking = xp.abs((xp.conj(views) * w_e[..., None, :]).sum(-1)) ** 2
            bound = xp.sqrt(self.rho_target * (masking + (self.noise_w / g_max)[..., None]))
            out = project_onto_slabs(w_c, views, bound, xp)
        rho, _ = worst_warden(system, uav_xy, antenna_x, out, w_e, xp)
        return out * xp.sqrt(xp.minimum(self.rho_target / xp.maximum(rho, 1e-300), 1.0))[..., None]

    def reach_radius(self, slots_after: Array) -> Array:
        """How far from the destination the next way-point may be with ``slots_after`` slots left after it (m)."""
        return slots_after * (self.max_speed * self.slot_duration) + self.final_radius

    def __call__(
        self,
        act: PhysicalAction,
        uav_xy: Array,
        slots_after: Array,
        gain: Array,
        cosine: Array,
        xp: Any = None,
        system: Any = None,
    ) -> tuple[PhysicalAction, LayerMoves]:
        """Apply the layer to ``act`` taken at ``uav_xy`` (..., 2) with ``slots_after`` (...,) slots
        left after this one; ``gain, cosine = physics.geometry(system, uav_xy)`` (..., E).

        With ``system`` (the :class:`~uavma.model.physics.SystemModel`) and ``scenario.warden_radius >
        0``, ``w_c`` is projected onto the precoders covert for every Warden position of the disc
        (:meth:`robust_covert`) instead of onto the nominal Warden's slab.
        """
        xp = namespace(xp, uav_xy)
        c, w = self.covert_index, self.warden_index
        # unit-modulus steering vectors of the covert user and the Warden: (..., 2, N)
        if self.interference or self.covert:
            a = steering_vector(act.antenna_x, cosine[..., c : w + 1], self.wavelength, xp)
            a_c, a_w = a[..., 0, :], a[..., 1, :]
        w_c, w_e, v = act.w_c, act.w_e, act.velocity
        zero = xp.zeros_like(gain[..., 0])
        moved_e = moved_c = moved_v = zero
        if self.interference:
            w_e = project_onto_complement(act.w_e, a_c, xp)
            moved_e = _norm_c(w_e - act.w_e, xp)
        if self.covert and system is not None and system.warden_radius > 0:
            w_c = self.robust_covert(system, uav_xy, act.antenna_x, act.w_c, w_e, xp)
            moved_c = _norm_c(w_c - act.w_c, xp)
        elif self.covert:
            # |h_w^H w|^2 = g_w |a_w^H w|^2: the slab in the unit-modulus a_w with bound / sqrt(g_w)
            leak_e = xp.abs((xp.conj(a_w) * w_e).sum(-1)) ** 2
            bound = xp.sqrt(self.rho_target * (leak_e + self.noise_w / gain[..., w]))
            w_c = project_onto_slab(act.w_c, a_w, bound, xp)
            moved_c = _norm_c(w_c - act.w_c, xp)
        if self.arrival:
            v = project_velocity_reachable(
                act.velocity,
                uav_xy,
                self.destination,
                self.reach_radius(slots_after),
                self.max_speed,
                self.slot_duration,
                self.lo,
                self.hi,
                xp,
            )
            moved_v = xp.sqrt(speed_squared(v - act.velocity))
        return PhysicalAction(velocity=v, w_c=w_c, w_e=w_e, antenna_x=act.antenna_x), LayerMoves(
            moved_c, moved_e, moved_v
        )


def _norm_c(x: Array, xp: Any) -> Array:
    return xp.sqrt((xp.real(x) ** 2 + xp.imag(x) ** 2).sum(-1))


def feasible_plan(
    config: Config, velocity: Any, w_c: Any, w_e: Any, antenna_x: Any, layer: FeasibleLayer | None = None
) -> tuple[PhysicalAction, LayerMoves]:
    """A whole physical plan (the arguments of :func:`uavma.evaluate_plan`, each (T, ...)) passed
    slot by slot through the feasible layer, as the environment would execute it.

    The plan should already satisfy the paper's constraints (speed, power, antennas; e.g. the
    output of :class:`ActionProjection`).  Returns the corrected plan and, per slot, how far each
    projection moved it; ``evaluate_plan`` on the result is covert in every slot and arrives.
    """
    from uavma.model.physics import geometry

    system = SystemModel.from_config(config)
    layer = layer or FeasibleLayer.from_system(
        system, FeasibleLayer.steps_of(config.with_overrides({"action.layer": "feasible"}))
    )
    s = config.scenario
    q = np.asarray(s.start, dtype=np.float64)
    out, moves = [], []
    for t in range(s.slots):
        act = PhysicalAction(
            np.asarray(velocity[t], np.float64),
            np.asarray(w_c[t], np.complex128),
            np.asarray(w_e[t], np.complex128),
            np.asarray(antenna_x[t], np.float64),
        )
        act, moved = layer(act, q, s.slots - t - 1, *geometry(system, q, xp=np), xp=np, system=system)
        q = q + act.velocity * s.slot_duration
        out.append(act)
        moves.append(moved)
    stack = lambda rows: np.stack([np.asarray(r) for r in rows])  # noqa: E731
    actions = PhysicalAction(*(stack(f) for f in zip(*out, strict=True)))
    return actions, LayerMoves(*(stack(f) for f in zip(*moves, strict=True)))
