"""Action projection (SPEC §6): every action in the box maps to a feasible physical action."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from uavma import Config
from uavma.layers.projection import ActionProjection, ula_positions
from uavma.model.physics import antenna_feasible, power_feasible, speed_feasible

CFG = Config()
unit = st.floats(-1.0, 1.0, allow_nan=False, width=64)


def _box_action(dim: int):
    return arrays(np.float64, (dim,), elements=unit)


@st.composite
def config_and_action(draw, variant: str = "full"):
    n = draw(st.integers(1, 8))
    wavelength = draw(st.sampled_from([0.05, 0.125, 0.3]))
    length = (n - 1) * wavelength / 2 + draw(st.floats(0.0, 2.0)) + (0.01 if n == 1 else 0.0)
    config = Config.from_dict(
        {
            "radio": {
                "antennas": n,
                "wavelength": wavelength,
                "array_length": length,
                "max_power_w": draw(st.floats(1e-3, 100.0)),
            },
            "scenario": {"max_speed": draw(st.floats(10.0, 100.0))},  # >= 10 m/s keeps the destination reachable
        }
    )
    proj = ActionProjection.from_config(config, variant)
    return config, proj, draw(_box_action(proj.dim))


@settings(max_examples=300, deadline=None)
@given(config_and_action())
def test_any_box_action_is_feasible_after_projection(case) -> None:
    config, proj, y = case
    r = config.radio
    a = proj(y)
    assert speed_feasible(a.velocity, config.scenario.max_speed)
    assert power_feasible(a.w_c, a.w_e, r.max_power_w)
    assert antenna_feasible(a.antenna_x, r.array_length, r.wavelength)
    # the checks above carry a 1e-9 relative tolerance; the projection meets them with rounding only
    assert np.hypot(*a.velocity) <= config.scenario.max_speed * (1 + 1e-12)
    assert np.sum(np.abs(a.w_c) ** 2 + np.abs(a.w_e) ** 2) <= r.max_power_w * (1 + 1e-12)
    assert a.antenna_x[0] == 0.0 and a.antenna_x[-1] <= r.array_length * (1 + 1e-12)
    assert np.all(np.diff(a.antenna_x) >= r.wavelength / 2 * (1 - 1e-12))


@settings(max_examples=200, deadline=None)
@given(_box_action(27))
def test_projection_is_the_euclidean_projection(y) -> None:
    proj = ActionProjection.from_config(CFG)
    a = proj(y)
    raw_v = 35.0 * y[:2]
    raw_w = y[2:22]  # sqrt(p_max) = 1
    if np.hypot(*raw_v) <= 35.0:
        np.testing.assert_allclose(a.velocity, raw_v, rtol=1e-14)
    else:  # radially scaled onto the circle: same direction, length v_max
        assert np.hypot(*a.velocity) == pytest.approx(35.0, rel=1e-12)
        np.testing.assert_allclose(a.velocity / 35.0, raw_v / np.hypot(*raw_v), rtol=1e-12, atol=1e-15)
    w = np.concatenate([a.w_c.real, a.w_c.imag, a.w_e.real, a.w_e.imag])
    if np.sum(raw_w**2) <= 1.0:
        np.testing.assert_allclose(w, raw_w, rtol=1e-14)
    else:
        assert np.sum(w**2) == pytest.approx(1.0, rel=1e-12)
        np.testing.assert_allclose(w, raw_w / np.linalg.norm(raw_w), rtol=1e-12, atol=1e-15)


def test_antenna_layer_by_hand() -> None:
    proj = ActionProjection.from_config(CFG)
    y = np.zeros(27)
    y[22] = 0.5  # span (0.5 + 1)/2 = 0.75
    y[23:27] = [0.1, -0.2, 0.3, 0.0]
    ratios = np.exp(4 * y[23:27]) / np.exp(4 * y[23:27]).sum()
    spacing = ratios * 0.75 * (1.0 - 4 * 0.0625) + 0.0625
    np.testing.assert_allclose(proj(y).antenna_x, np.concatenate([[0.0], np.cumsum(spacing)]), rtol=1e-14)


@settings(max_examples=100, deadline=None)
@given(_box_action(22))
def test_fixed_antenna_keeps_the_half_wavelength_ula(y) -> None:
    a = ActionProjection.from_config(CFG, "fixed_antenna")(y)
    np.testing.assert_array_equal(a.antenna_x, ula_positions(5, 0.125))
    np.testing.assert_allclose(np.diff(a.antenna_x), 0.0625)


@settings(max_examples=50, deadline=None)
@given(arrays(np.float64, (40, 25), elements=unit))
def test_fixed_trajectory_ends_within_the_arrival_radius(ys) -> None:
    s = CFG.scenario
    a = ActionProjection.from_config(CFG, "fixed_trajectory")(ys)
    end = np.asarray(s.start) + a.velocity.sum(axis=0) * s.slot_duration
    assert math.dist(end, s.destination) <= s.arrival_radius
    assert math.dist(end, s.destination) < 1e-9
    assert np.all(np.hypot(*a.velocity.T) <= s.max_speed)


def test_projection_is_batched() -> None:
    proj = ActionProjection.from_config(CFG)
    ys = np.random.default_rng(0).uniform(-1, 1, size=(7, 3, 27))
    batch = proj(ys)
    one = proj(ys[4, 2])
    for got, want in zip(batch, one, strict=True):
        np.testing.assert_allclose(got[4, 2], want, rtol=1e-15)
