"""``uavma.solve_slot`` (SPEC §12): each position's antennas and beams, against slow independent
searches of the same problem (exhaustive for two antennas, multi-start coordinate searches for
more), and the properties the mission's optimum relies on."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

import uavma
from uavma import Config
from uavma.layers.projection import ula_positions
from uavma.model.physics import antenna_feasible, power_feasible, slot_metrics
from uavma.model.system import SystemModel
from uavma.solvers.beams import BeamSolver
from uavma.solvers.slot import SlotSolver, start_arrays


def _values(config: Config, xy: np.ndarray, x: np.ndarray) -> np.ndarray:
    """The solved beams' value at positions ``xy`` (..., 2) with antennas ``x`` (..., N)."""
    system = SystemModel.from_config(config)
    xy = np.broadcast_to(xy, (*x.shape[:-1], 2))
    sol = BeamSolver.from_system(system, config.reward)(system, xy.reshape(-1, 2), x.reshape(-1, x.shape[-1]))
    return sol.value.reshape(x.shape[:-1])


def _coordinate_search(config: Config, xy: np.ndarray, starts: np.ndarray, points: int = 41,
                       sweeps: int = 3) -> float:
    """The reference: from each start, every antenna in turn over ``points`` positions of its free
    interval (the others fixed, the beams solved for every candidate), ``sweeps`` times; the best."""
    half, length = config.radio.wavelength / 2, config.radio.array_length
    x = starts.copy()
    rows, n = x.shape
    value = _values(config, xy, x)
    for _ in range(sweeps):
        for j in range(n):
            lo = x[:, j - 1] + half if j > 0 else np.zeros(rows)
            hi = x[:, j + 1] - half if j < n - 1 else np.full(rows, length)
            candidates = np.repeat(x[:, None, :], points + 1, axis=1)  # the last one: where it is
            candidates[:, :points, j] = lo[:, None] + (hi - lo)[:, None] * np.linspace(0.0, 1.0, points)
            found = _values(config, xy, candidates)
            best = np.argmax(found, axis=-1)
            x, value = candidates[np.arange(rows), best], found[np.arange(rows), best]
    return float(value.max())


def _slot(config: Config, xy: np.ndarray):
    system = SystemModel.from_config(config)
    return SlotSolver.from_system(system, config.reward)(system, xy)


def test_two_antennas_against_an_exhaustive_search_of_the_gap() -> None:
    config = Config().with_overrides({"radio.antennas": 2})
    half, length = config.radio.wavelength / 2, config.radio.array_length
    xy = np.array([[120.0, 200.0], [240.0, 60.0], [30.0, 280.0]])
    gaps = np.linspace(half, length, 2001)
    arrays = np.stack([np.zeros_like(gaps), gaps], -1)
    exhaustive = _values(config, xy[:, None, :], np.broadcast_to(arrays, (len(xy), *arrays.shape))).max(-1)
    found = _slot(config, xy).value
    # the search is continuous: it may end between the 2001 gaps, never far below their best
    assert (found >= exhaustive * (1 - 1e-3)).all(), found / exhaustive


@pytest.mark.parametrize("overrides, antennas", [({"radio.antennas": 3}, 3), ({}, 5),
                                                  ({"radio.steering": "ula", "radio.antennas": 4}, 4)])
def test_against_a_multistart_coordinate_search(overrides, antennas) -> None:
    config = Config().with_overrides(overrides)
    rng = np.random.default_rng(17)
    xy = rng.uniform(0.0, 300.0, (3, 2))
    starts = start_arrays(antennas, config.radio.wavelength, config.radio.array_length, 10, seed=99)[2:]
    reference = np.array([_coordinate_search(config, q, starts) for q in xy])
    found = _slot(config, xy).value
    assert (found >= 0.99 * reference).all(), found / reference


unit = st.floats(0.0, 1.0, allow_nan=False)


@settings(max_examples=6, deadline=None)
@given(st.sampled_from([{}, {"radio.steering": "ula"}, {"radio.antennas": 7}, {"scenario.warden_radius": 20.0},
                        {"scenario.iot_nodes": [[150, 150]], "radio.antennas": 6}]),
       st.lists(st.tuples(unit, unit), min_size=1, max_size=4))
# over a disc the search's array alone ended at 0.940 x the ULA here, before the ULA was also polished
@example(overrides={"scenario.warden_radius": 20.0}, points=[(1.0, 0.125)])
def test_solved_slots_are_feasible_and_never_below_the_ula(overrides, points) -> None:
    config = Config().with_overrides(overrides)
    system = SystemModel.from_config(config)
    lo, hi = system.lo, system.hi
    xy = lo + np.array(points) * (hi - lo)
    sol = _slot(config, xy)
    assert antenna_feasible(sol.antenna_x, system.array_length, system.wavelength, xp=np).all()
    assert (sol.antenna_x[:, 0] == 0.0).all()  # translation changes nothing: x_1 = 0
    assert power_feasible(sol.w_c, sol.w_e, system.max_power_w, xp=np).all()
    slot = slot_metrics(system, xy, sol.antenna_x, sol.w_c, sol.w_e, np.zeros_like(xy), xp=np)
    assert slot.covert_ok.all()  # over the Warden's disc when it has a radius
    # the beams are solve_beams' at those antennas, bit for bit
    w_c, w_e = uavma.solve_beams(config, xy, sol.antenna_x)
    np.testing.assert_array_equal(sol.w_c, w_c)
    np.testing.assert_array_equal(sol.w_e, w_e)
    ula = ula_positions(system.num_antennas, system.wavelength)
    ula_value = _values(config, xy, np.broadcast_to(ula, sol.antenna_x.shape))
    assert (sol.value >= ula_value).all()


def test_the_slot_value_is_invariant_under_translating_the_array() -> None:
    config = Config()
    rng = np.random.default_rng(3)
    xy = rng.uniform(0.0, 300.0, (8, 2))
    x = start_arrays(5, 0.125, 1.0, 16, seed=3)[8:]
    x = x * (0.7 / x[:, -1:])  # spans of 0.7 m, shifted by up to 0.3 m
    shifted = x + rng.uniform(0.0, 0.3, (8, 1))
    np.testing.assert_allclose(_values(config, xy, shifted), _values(config, xy, x), rtol=1e-9)


def test_a_position_does_not_depend_on_its_batch() -> None:
    config = Config()
    xy = np.random.default_rng(5).uniform(0.0, 300.0, (5, 2))
    together = _slot(config, xy)
    for k in range(len(xy)):
        alone = _slot(config, xy[k])
        for a, b in zip(alone, together, strict=True):
            np.testing.assert_array_equal(a, b[k])


def test_per_row_layouts_as_a_vector_environment_passes_them() -> None:
    config = Config()
    system = SystemModel.from_config(config)
    rng = np.random.default_rng(8)
    layouts = system.entity_xy[None] + rng.uniform(-40.0, 40.0, (3, *system.entity_xy.shape))
    xy = rng.uniform(0.0, 300.0, (3, 2))
    batched = SlotSolver.from_system(system, config.reward)(dataclasses.replace(system, entity_xy=layouts), xy)
    for k in range(3):
        own = dataclasses.replace(system, entity_xy=layouts[k])
        alone = SlotSolver.from_system(own, config.reward)(own, xy[k])
        np.testing.assert_array_equal(alone.antenna_x, batched.antenna_x[k])
        np.testing.assert_array_equal(alone.value, batched.value[k])


def test_one_antenna_has_nothing_to_search() -> None:
    config = Config().with_overrides({"radio.antennas": 1})
    x, w_c, w_e = uavma.solve_slot(config, np.array([[100.0, 100.0]]))
    assert x.shape == (1, 1) and x[0, 0] == 0.0
    np.testing.assert_array_equal(uavma.solve_beams(config, np.array([[100.0, 100.0]]), x)[0], w_c)


@pytest.mark.parametrize("uav_xy, message", [
    (np.array([np.nan, 1.0]), "uav_xy: contains NaN or inf"),
    (np.zeros(3), r"uav_xy: expected shape \(\.\.\., 2\)"),
    (np.array(["a", "b"]), "uav_xy: expected a real numeric array"),
])
def test_solve_slot_names_a_bad_input(uav_xy, message) -> None:
    with pytest.raises(ValueError, match=message):
        uavma.solve_slot(Config(), uav_xy)


@pytest.mark.parametrize("uav_xy, antenna_x, message", [
    (np.array([np.inf, 1.0]), np.arange(5) * 0.0625, "uav_xy: contains NaN or inf"),
    (np.zeros(2), np.zeros(5), "antenna_x: adjacent antennas must be at least lambda/2"),
    (np.zeros(2), np.arange(5) * 0.3, r"antenna_x: .*within \[0, 1\] m"),
    (np.zeros((3, 2)), np.tile(np.arange(5) * 0.0625, (2, 1)), "uav_xy, antenna_x: leading shapes"),
    (np.zeros(2), np.arange(4) * 0.0625, r"antenna_x: expected shape \(\.\.\., 5\)"),
])
def test_solve_beams_names_a_bad_input(uav_xy, antenna_x, message) -> None:
    with pytest.raises(ValueError, match=message):
        uavma.solve_beams(Config(), uav_xy, antenna_x)
