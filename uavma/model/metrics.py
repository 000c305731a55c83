"""``evaluate_plan``: the metrics of a complete plan, evaluated exactly as given (SPEC §5).

Nothing is clipped or repaired; every constraint of the optimization problem is reported as a
per-slot flag instead, so a plan from any source (a trained policy, the planner, a hand-made
trajectory) can be checked with the same physics the environment uses.
"""

from __future__ import annotations

from dataclasses import dataclass, fields
from typing import Any

import numpy as np

from uavma.model.config import Config
from uavma.model.physics import (
    SystemModel,
    antenna_feasible,
    inside_area,
    power_feasible,
    slot_metrics,
    speed_feasible,
)

__all__ = ["PlanMetrics", "evaluate_plan", "plan_objective", "EpisodeTotals", "METRIC_COLUMNS", "checked_array"]


@dataclass
class EpisodeTotals:
    """The SPEC §8 totals of one episode; the field names are the CSV columns (:data:`METRIC_COLUMNS`).

    The environment adds each slot as it runs (:meth:`add_slot`); a plan evaluated as a whole gives
    the same totals through :meth:`from_plan`.  Everything that writes or reads episode metrics
    (environment, rollout, Planner, training CSV, tables) uses these names.
    """

    reward: float = 0.0
    harvested_energy_J: float = 0.0  # J, all nodes, all slots
    sum_rate: float = 0.0  # bit/s/Hz summed over slots
    covert_sum_rate: float = 0.0  # the covert slots' rate only
    propulsion_energy_J: float = 0.0
    covert_violations: int = 0
    reached: int = 0  # 0/1

    def add_slot(self, reward: Any, energy_J: Any, rate: Any, covert_ok: Any, propulsion_J: Any) -> None:
        """Add one slot: floats and a bool of one environment, or, elementwise, (K,) arrays of K
        environments (the vector environment keeps its totals as an instance of (K,) arrays)."""
        self.reward += reward
        self.harvested_energy_J += energy_J
        self.sum_rate += rate
        self.covert_sum_rate += rate * covert_ok  # the rate, or exactly 0 in a slot that is not covert
        self.propulsion_energy_J += propulsion_J
        self.covert_violations += 1 - covert_ok

    @classmethod
    def from_plan(cls, plan: "PlanMetrics", reward: float) -> "EpisodeTotals":
        return cls(reward, plan.total_harvested_energy, plan.sum_rate, plan.covert_sum_rate,
                   plan.total_propulsion_energy, plan.covert_violations, int(plan.reached))

    def as_dict(self) -> dict[str, float]:
        return {f.name: getattr(self, f.name) for f in fields(self)}


#: Episode metrics of SPEC §8, in CSV column order.
METRIC_COLUMNS = tuple(f.name for f in fields(EpisodeTotals))


@dataclass(frozen=True)
class PlanMetrics:
    """Per-slot quantities, constraint flags and totals of one plan (T slots, M IoT nodes)."""

    position: np.ndarray  # (T+1, 3) m, way-points q_0..q_T
    harvested_energy: np.ndarray  # (T, M) J
    covert_rate: np.ndarray  # (T,) bit/s/Hz
    propulsion_energy: np.ndarray  # (T,) J
    detection_error: np.ndarray  # (T,) xi*
    covert_ok: np.ndarray  # (T,) bool
    power_ok: np.ndarray  # (T,) bool
    antenna_ok: np.ndarray  # (T,) bool
    speed_ok: np.ndarray  # (T,) bool
    in_bounds: np.ndarray  # (T+1,) bool
    reached: bool
    total_harvested_energy: float  # J
    sum_rate: float  # bit/s/Hz summed over slots
    covert_sum_rate: float  # rate of the covert slots only
    total_propulsion_energy: float  # J
    covert_violations: int

    @property
    def feasible(self) -> bool:
        """Every constraint holds: covert, power, antennas, speed, inside the area, arrived."""
        return bool(self.covert_ok.all() and self.power_ok.all() and self.antenna_ok.all() and self.speed_ok.all()
                    and self.in_bounds.all() and self.reached)

    def violated_constraints(self) -> list[str]:
        """Human-readable list of the constraints that fail (empty when feasible)."""
        out = []
        for name, flags in (
            ("covertness", self.covert_ok),
            ("power", self.power_ok),
            ("antenna positions", self.antenna_ok),
            ("speed", self.speed_ok),
            ("area", self.in_bounds),
        ):
            bad = np.flatnonzero(~flags)
            if bad.size:
                out.append(f"{name} violated in {bad.size} slot(s), first at t={int(bad[0])}")
        if not self.reached:
            out.append("destination not reached")
        return out

    def summary(self) -> dict[str, Any]:
        """The scalar totals, JSON-ready."""
        return {
            "total_harvested_energy": self.total_harvested_energy,
            "sum_rate": self.sum_rate,
            "covert_sum_rate": self.covert_sum_rate,
            "total_propulsion_energy": self.total_propulsion_energy,
            "covert_violations": self.covert_violations,
            "reached": self.reached,
            "feasible": self.feasible,
        }

    def arrays(self) -> dict[str, np.ndarray]:
        return {f.name: getattr(self, f.name) for f in fields(self) if isinstance(getattr(self, f.name), np.ndarray)}


def checked_array(name: str, value: Any, shape: tuple[int, ...], complex_ok: bool, leading: bool = False
                  ) -> np.ndarray:
    """``value`` as a float64 (complex128) array of ``shape`` (with ``leading``: of any leading shape
    and this trailing one), else a ValueError naming ``name``: a non-numeric dtype, another shape,
    NaN or inf."""
    arr = np.asarray(value)
    kind = arr.dtype.kind
    allowed = "iufc" if complex_ok else "iuf"
    if kind not in allowed:
        what = "a real or complex numeric array" if complex_ok else "a real numeric array"
        raise ValueError(f"{name}: expected {what}, got dtype {arr.dtype}")
    if leading:
        if arr.ndim < len(shape) or arr.shape[arr.ndim - len(shape):] != shape:
            raise ValueError(f"{name}: expected shape (..., {', '.join(map(str, shape))}), got {arr.shape}")
    elif arr.shape != shape:
        raise ValueError(f"{name}: expected shape {shape}, got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name}: contains NaN or inf")
    return arr.astype(np.complex128 if complex_ok else np.float64)


def evaluate_plan(config: Config, velocity: Any, w_c: Any, w_e: Any, antenna_x: Any) -> PlanMetrics:
    """Evaluate a complete plan exactly as given.

    Args:
        config: the scenario.
        velocity: (T, 2) m/s; the UAV flies ``q_{t+1} = q_t + v(t) delta`` from ``q_0 = start``.
        w_c, w_e: (T, N) complex precoders (``||w||^2`` in W) of the covert and energy signals.
        antenna_x: (T, N) antenna positions along the array, m.

    Raises:
        ValueError: naming the argument, on a wrong shape, a non-numeric dtype, NaN or inf.
    """
    s = config.scenario
    t_slots, n = s.slots, config.radio.antennas
    velocity = checked_array("velocity", velocity, (t_slots, 2), complex_ok=False)
    w_c = checked_array("w_c", w_c, (t_slots, n), complex_ok=True)
    w_e = checked_array("w_e", w_e, (t_slots, n), complex_ok=True)
    antenna_x = checked_array("antenna_x", antenna_x, (t_slots, n), complex_ok=False)

    system = SystemModel.from_config(config)
    xy = np.asarray(system.waypoints(velocity, xp=np))
    slot = slot_metrics(system, xy[:-1], antenna_x, w_c, w_e, velocity, xp=np)
    position = np.column_stack([xy, np.full(t_slots + 1, s.altitude)])
    covert_ok = np.asarray(slot.covert_ok, dtype=bool)
    reached = bool(system.reached(np.hypot(*(xy[-1] - np.asarray(system.destination)))))
    return PlanMetrics(
        position=position,
        harvested_energy=slot.harvested_energy,
        covert_rate=slot.covert_rate,
        propulsion_energy=slot.propulsion_energy,
        detection_error=slot.detection_error,
        covert_ok=covert_ok,
        power_ok=np.asarray(power_feasible(w_c, w_e, system.max_power_w, xp=np), dtype=bool),
        antenna_ok=np.asarray(antenna_feasible(antenna_x, system.array_length, system.wavelength, xp=np), dtype=bool),
        speed_ok=np.asarray(speed_feasible(velocity, system.max_speed), dtype=bool),
        in_bounds=np.asarray(inside_area(xy, system.area), dtype=bool),
        reached=reached,
        total_harvested_energy=float(slot.harvested_energy.sum()),
        sum_rate=float(slot.covert_rate.sum()),
        covert_sum_rate=float(slot.covert_rate[covert_ok].sum()),
        total_propulsion_energy=float(slot.propulsion_energy.sum()),
        covert_violations=int((~covert_ok).sum()),
    )


def plan_objective(config: Config, metrics: PlanMetrics) -> float:
    """Episode objective: the reward summed over slots without shaping, penalties or arrival bonus."""
    from uavma.model.reward import RewardModel

    model = RewardModel.from_config(config)
    return float(model.objective(metrics.harvested_energy.sum(axis=1), metrics.covert_rate,
                                 metrics.propulsion_energy).sum())
