"""evaluate_plan (SPEC §5): exactly as given, flags instead of repairs, clear input errors."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from uavma import Config, evaluate_plan
from uavma.layers.projection import straight_line_velocity, ula_positions
from uavma.model.metrics import METRIC_COLUMNS, EpisodeTotals, plan_objective

CFG = Config()
T, N = 40, 5


def straight_plan(power_c: float = 0.0, power_e: float = 0.5):
    v = np.tile(straight_line_velocity(CFG), (T, 1))
    w_c = np.full((T, N), math.sqrt(power_c / N), dtype=complex)
    w_e = np.full((T, N), math.sqrt(power_e / N), dtype=complex)
    x = np.tile(ula_positions(N, 0.125), (T, 1))
    return v, w_c, w_e, x


def test_straight_line_plan_by_hand() -> None:
    m = evaluate_plan(CFG, *straight_plan())
    assert m.position.shape == (41, 3) and m.harvested_energy.shape == (40, 4)
    np.testing.assert_allclose(m.position[-1], [280, 280, 60], atol=1e-9)
    assert m.reached and m.power_ok.all() and m.antenna_ok.all() and m.speed_ok.all() and m.in_bounds.all()
    # no covert signal: rate 0, xi* = 1, every slot covert
    assert m.sum_rate == 0.0 and m.covert_violations == 0 and np.all(m.detection_error == 1.0)
    assert m.feasible and m.violated_constraints() == []
    # constant speed 9.9 m/s: E_u = 40 * P(9.9)
    from uavma.model.physics import propulsion_power

    speed = math.hypot(7.0, 7.0)
    assert m.total_propulsion_energy == pytest.approx(40 * float(propulsion_power(np.float64(speed**2), CFG.uav_power)),
                                                      rel=1e-12)
    assert np.isfinite(plan_objective(CFG, m))


def test_infeasible_plans_are_flagged_not_repaired() -> None:
    v, w_c, w_e, x = straight_plan(power_c=0.2, power_e=0.5)
    v[3] = [50.0, 0.0]  # too fast
    v[4] = [-50.0, 0.0]
    w_e[7] *= 3.0  # too much power
    x[9, 2] = x[9, 1] + 0.01  # antennas too close
    x[10, -1] = 1.2  # beyond the array
    v[20:] = [-20.0, -20.0]  # leaves the area and misses the destination
    m = evaluate_plan(CFG, v, w_c, w_e, x)
    assert not m.speed_ok[3] and not m.speed_ok[4] and m.speed_ok[:3].all()
    assert not m.power_ok[7] and m.power_ok[:7].all()
    assert not m.antenna_ok[9] and not m.antenna_ok[10] and m.antenna_ok[:9].all()
    assert not m.in_bounds.all() and not m.reached and not m.feasible
    # evaluated exactly as given: the position integrates the too-fast velocity
    np.testing.assert_allclose(m.position[4, :2], m.position[3, :2] + [50.0, 0.0])
    text = " ".join(m.violated_constraints())
    for word in ("power", "antenna", "speed", "area", "destination"):
        assert word in text


@pytest.mark.parametrize(
    "index,value,name,phrase",
    [
        (0, np.zeros((39, 2)), "velocity", "shape"),
        (1, np.zeros((40, 4), complex), "w_c", "shape"),
        (2, np.full((40, 5), "a"), "w_e", "dtype"),
        (3, np.full((40, 5), np.nan), "antenna_x", "NaN"),
        (0, np.full((40, 2), np.inf), "velocity", "inf"),
        (0, np.zeros((40, 2), complex), "velocity", "real"),
    ],
)
def test_malformed_input_names_the_argument(index, value, name, phrase) -> None:
    args = list(straight_plan())
    args[index] = value
    with pytest.raises(ValueError, match=name) as err:
        evaluate_plan(CFG, *args)
    assert phrase in str(err.value)


_slot = st.tuples(st.floats(-1e3, 1e3), st.floats(0, 1e-2), st.floats(0, 30), st.booleans(), st.floats(0, 1e4))


@settings(max_examples=50, deadline=None)
@given(st.lists(st.lists(_slot, min_size=3, max_size=3), min_size=1, max_size=12))
def test_episode_totals_of_arrays_are_the_totals_of_each_environment(slots) -> None:
    """The vector environment's totals (one EpisodeTotals of (K,) arrays) equal, bit for bit, those
    each environment adds up alone from floats and bools; a slot that is not covert adds 0 to the
    covert rate and 1 to the violations."""
    k = len(slots[0])
    alone = [EpisodeTotals() for _ in range(k)]
    together = EpisodeTotals(**{name: np.zeros(k) for name in METRIC_COLUMNS})
    for step in slots:
        for totals, (reward, energy, rate, covert_ok, propulsion) in zip(alone, step, strict=True):
            totals.add_slot(reward, energy, rate, covert_ok, propulsion)
        reward, energy, rate, covert_ok, propulsion = (np.array(column) for column in zip(*step, strict=True))
        together.add_slot(reward, energy, rate, covert_ok, propulsion)
    for i, totals in enumerate(alone):
        assert totals.covert_violations == sum(not s[i][3] for s in slots)
        covert_rate = 0.0
        for step in slots:
            if step[i][3]:
                covert_rate += step[i][2]
        assert totals.covert_sum_rate == covert_rate
        for name, value in totals.as_dict().items():
            assert getattr(together, name)[i] == value, name
