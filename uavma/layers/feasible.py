"""The feasible action layer (``action.layer: feasible``, SPEC §10; docs/action-layer.md).

After the paper's projection (:mod:`uavma.layers.projection`), three exact closed-form Euclidean
projections -- interference, covert, arrival -- make every slot covert and every episode arrive,
whatever the action.  Written against the array API like the projection, so the environment,
:func:`feasible_plan` users and the Planner can all use it.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Collection, NamedTuple

import numpy as np

from uavma.layers.projection import PhysicalAction
from uavma.layers.reachable import project_velocity_reachable
from uavma.model._array import namespace
from uavma.model.config import Config
from uavma.model.physics import COVERT_MARGIN, SystemModel, max_covert_ratio, steering_vector
from uavma.model.propulsion import speed_squared

__all__ = [
    "FeasibleLayer",
    "LayerMoves",
    "project_onto_slab",
    "project_onto_slabs",
    "project_onto_complement",
    "project_velocity_reachable",
    "feasible_plan",
    "ARRIVAL_MARGIN",
    "AREA_MARGIN",
    "LAYER_STEPS",
]

Array = Any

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

    system: SystemModel  # the constants (noise, wavelength, entities, speed, slot, destination)
    rho_target: float  # rho_max (1 - COVERT_MARGIN)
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
        ``solved`` and ``path`` arrival alone (the solved beams are covert and interference-free by
        construction)."""
        if config.action.layer in ("solved", "path"):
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
            system=system,
            rho_target=max_covert_ratio(system.covertness) * (1.0 - COVERT_MARGIN),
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
            views = steering_vector(antenna_x, xp.stack(found, axis=-1), self.system.wavelength, xp)  # (..., J, N)
            masking = xp.abs((xp.conj(views) * w_e[..., None, :]).sum(-1)) ** 2
            bound = xp.sqrt(self.rho_target * (masking + (self.system.noise_w / g_max)[..., None]))
            out = project_onto_slabs(w_c, views, bound, xp)
        rho, _ = worst_warden(system, uav_xy, antenna_x, out, w_e, xp)
        return out * xp.sqrt(xp.minimum(self.rho_target / xp.maximum(rho, 1e-300), 1.0))[..., None]

    def reach_radius(self, slots_after: Array) -> Array:
        """How far from the destination the next way-point may be with ``slots_after`` slots left after it (m)."""
        return slots_after * (self.system.max_speed * self.system.slot_duration) + self.final_radius

    def __call__(self, act: PhysicalAction, uav_xy: Array, slots_after: Array, gain: Array, cosine: Array,
                 xp: Any = None, system: Any = None) -> tuple[PhysicalAction, LayerMoves]:
        """Apply the layer to ``act`` taken at ``uav_xy`` (..., 2) with ``slots_after`` (...,) slots
        left after this one; ``gain, cosine = physics.geometry(system, uav_xy)`` (..., E).

        With ``system`` (the :class:`~uavma.model.physics.SystemModel` of this call's layout, e.g. a
        vector environment's K layouts) and ``scenario.warden_radius > 0``, ``w_c`` is projected onto
        the precoders covert for every Warden position of the disc (:meth:`robust_covert`) instead of
        onto the nominal Warden's slab; the layer's own constants come from ``self.system``.
        """
        xp = namespace(xp, uav_xy)
        c, w = self.system.covert_index, self.system.warden_index
        # unit-modulus steering vectors of the covert user and the Warden: (..., 2, N)
        if self.interference or self.covert:
            a = steering_vector(act.antenna_x, cosine[..., c : w + 1], self.system.wavelength, xp)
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
            bound = xp.sqrt(self.rho_target * (leak_e + self.system.noise_w / gain[..., w]))
            w_c = project_onto_slab(act.w_c, a_w, bound, xp)
            moved_c = _norm_c(w_c - act.w_c, xp)
        if self.arrival:
            s = self.system
            v = project_velocity_reachable(act.velocity, uav_xy, s.destination, self.reach_radius(slots_after),
                                           s.max_speed, s.slot_duration, self.lo, self.hi, xp)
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
