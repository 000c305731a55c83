"""The system model (SPEC §2) against hand-derived values, Monte Carlo and its own properties."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch
from scipy.optimize import minimize_scalar

from uavma import Config
from uavma.model.config import UavPower
from uavma.model.physics import (
    SystemModel,
    beam_gains,
    channels,
    covert_rate,
    detection_error,
    detection_error_at,
    direction_cosine,
    geometry,
    harvested_energy,
    hover_power,
    max_covert_ratio,
    optimal_threshold,
    path_gain,
    propulsion_power,
    slot_metrics,
    steering_phase,
    steering_vector,
    warden_powers,
)

CFG = Config()
SYS = SystemModel.from_config(CFG)


def _printed_xi_star(rho: float) -> float:
    """Paper eq. minimal_DEP exactly as printed."""
    return 1 + math.exp(-(1 + rho) / rho * math.log(1 + rho)) - math.exp(-1 / rho * math.log(1 + rho))


# ---- channel -------------------------------------------------------------------------------


@pytest.mark.parametrize("steering", ["paper", "ula"])
def test_beam_right_above_a_node_gives_full_array_gain(steering: str) -> None:
    # UAV right above node 0, w along that node's steering vector with ||w||^2 = p:
    # |h^H w|^2 = g |a^H a|^2 p / N = beta0 z^-alpha N p.
    system = SystemModel.from_config(Config.from_dict({"radio": {"steering": steering}}))
    node = system.entity_xy[0]
    x = np.array([0.0, 0.07, 0.2, 0.55, 0.9])  # any feasible positions
    h = channels(system, node, x)
    p = 0.8
    w = np.sqrt(p / 5) * h[0] / np.abs(h[0])  # unit-modulus along a_0
    expected = 10 ** (-40 / 10) * 60.0**-2 * 5 * p
    gain = np.abs(np.conj(h[0]) @ w) ** 2
    assert gain == pytest.approx(expected, rel=1e-12)
    # the real-arithmetic beam gains used by slot_metrics agree
    g, c = geometry(system, node)
    gc, ge = beam_gains(g, steering_phase(x, c, system.wavelength), w, np.zeros(5, complex))
    assert gc[0] == pytest.approx(expected, rel=1e-12)
    assert ge[0] == 0.0


def test_steering_vector_and_direction_cosines_by_hand() -> None:
    uav = np.array([10.0, 20.0])
    node = SYS.entity_xy[1]  # (150, 250)
    dx, dy = node - uav
    d = math.sqrt(dx**2 + dy**2 + 60.0**2)
    offset = (node - uav)[None, :]
    assert direction_cosine(offset, np.array([d]), "paper")[0] == pytest.approx(
        math.cos(math.asin(60.0 / d)), rel=1e-14
    )
    assert direction_cosine(offset, np.array([d]), "ula")[0] == pytest.approx(dx / d, rel=1e-14)
    x = np.array([0.0, 0.0625, 0.3])
    c = math.cos(math.asin(60.0 / d))
    a = steering_vector(x, np.array([c]), 0.125)[0]
    expected = np.exp(1j * 2 * math.pi / 0.125 * x * c)
    np.testing.assert_allclose(a, expected, rtol=1e-14)
    assert path_gain(np.float64(d), 1e-4, 2.0) == pytest.approx(1e-4 / d**2, rel=1e-14)


def test_channels_are_sqrt_gain_times_steering_vector() -> None:
    uav = np.array([123.0, 45.0])
    x = np.array([0.0, 0.1, 0.25, 0.5, 0.7])
    h = channels(SYS, uav, x)
    for i, (ex, ey) in enumerate(SYS.entity_xy):
        d = math.sqrt((ex - uav[0]) ** 2 + (ey - uav[1]) ** 2 + 60.0**2)
        c = math.sqrt(d**2 - 60.0**2) / d
        expected = math.sqrt(1e-4 * d**-2) * np.exp(1j * 2 * math.pi / 0.125 * x * c)
        np.testing.assert_allclose(h[i], expected, rtol=1e-12)


# ---- rates, energy, propulsion -------------------------------------------------------------


def test_covert_rate_and_harvested_energy_by_hand() -> None:
    assert covert_rate(np.float64(3e-17), np.float64(1e-17), 1e-17) == pytest.approx(math.log2(1 + 3 / 2))
    assert harvested_energy(np.float64(2e-8), np.float64(3e-8), 0.6, 1.0) == pytest.approx(0.6 * 5e-8)


def test_hover_power() -> None:
    assert hover_power(UavPower()) == pytest.approx(168.49, abs=1e-9)


def test_speed_minimizing_propulsion_power_is_about_10_2() -> None:
    p = UavPower()
    res = minimize_scalar(
        lambda v: float(propulsion_power(np.float64(v * v), p)),
        bounds=(0, 35),
        method="bounded",
        options={"xatol": 1e-6},
    )
    assert res.x == pytest.approx(10.2, abs=0.05)


@pytest.mark.parametrize("speed", [0.0, 1.0, 4.03, 10.0, 20.0, 35.0])
def test_propulsion_power_equals_the_printed_formula(speed: float) -> None:
    p = UavPower()
    v = speed
    printed = (
        p.P0 * (1 + 3 * v**2 / p.U_tip**2)
        + p.Pi * (math.sqrt(1 + v**4 / (4 * p.v0**4)) - v**2 / (2 * p.v0**2)) ** 0.5
        + 0.5 * p.d0 * p.rho * p.s * p.A * v**3
    )
    assert float(propulsion_power(np.float64(v * v), p)) == pytest.approx(printed, rel=1e-12)


# ---- the Warden ------------------------------------------------------------------------------


def test_detection_error_hand_values() -> None:
    assert float(detection_error(np.float64(1.0))) == pytest.approx(0.75, abs=1e-15)
    assert float(detection_error(np.float64(0.0))) == 1.0
    assert max_covert_ratio(0.1) == pytest.approx(0.3135, abs=5e-5)
    for rho in (1e-6, 0.05, 0.3135, 1.0, 5.0, 100.0):
        assert float(detection_error(np.float64(rho))) == pytest.approx(_printed_xi_star(rho), rel=1e-9, abs=1e-12)


def test_detection_error_is_decreasing_and_stable_near_zero() -> None:
    rho = np.logspace(-12, 3, 400)
    xi = detection_error(rho)
    assert np.all(np.diff(xi) < 0)
    assert np.all((xi > 0) & (xi <= 1))
    # xi* ~ 1 - rho/e for small rho (first order), where the printed form cancels
    np.testing.assert_allclose(1 - xi[:50], rho[:50] / math.e, rtol=1e-3)


@pytest.mark.parametrize("rho", [0.05, 0.3, 1.0, 5.0])
def test_optimal_threshold_minimizes_detection_error(rho: float) -> None:
    zeta0 = 2.5e-15
    zeta1 = zeta0 * (1 + rho)
    tau_star = float(optimal_threshold(np.float64(zeta0), np.float64(rho)))
    res = minimize_scalar(
        lambda t: float(detection_error_at(np.float64(t * zeta0), zeta0, zeta1)),
        bounds=(1e-6, 50),
        method="bounded",
        options={"xatol": 1e-10},
    )
    assert tau_star == pytest.approx(res.x * zeta0, rel=1e-4)
    assert float(detection_error_at(np.float64(tau_star), zeta0, zeta1)) == pytest.approx(
        float(detection_error(np.float64(rho))), abs=1e-12
    )


@pytest.mark.parametrize("rho", [0.05, 0.3, 1.0, 5.0])
def test_detection_error_by_monte_carlo_radiometer(rho: float) -> None:
    """Simulate the Warden's single observation under H0/H1 with the model's channel and precoders."""
    rng = np.random.default_rng(1234)
    uav = np.array([200.0, 80.0])
    x = np.array([0.0, 0.0625, 0.125, 0.1875, 0.25])
    h_w = channels(SYS, uav, x)[SYS.warden_index]
    w_e = rng.normal(size=5) + 1j * rng.normal(size=5)
    w_e *= math.sqrt(0.5) / np.linalg.norm(w_e)
    w_c = rng.normal(size=5) + 1j * rng.normal(size=5)
    gain_e = abs(np.conj(h_w) @ w_e) ** 2
    # scale w_c so that the Warden sees the requested rho = |h^H w_c|^2 / (|h^H w_e|^2 + sigma^2)
    zeta0, _ = warden_powers(0.0, gain_e, SYS.noise_w)
    w_c *= math.sqrt(rho * zeta0 / abs(np.conj(h_w) @ w_c) ** 2)
    zeta0, zeta1 = warden_powers(abs(np.conj(h_w) @ w_c) ** 2, gain_e, SYS.noise_w)
    tau = float(optimal_threshold(np.float64(zeta0), np.float64((zeta1 - zeta0) / zeta0)))

    n = 400_000

    def cn(size: int, var: float = 1.0) -> np.ndarray:
        return np.sqrt(var / 2) * (rng.normal(size=size) + 1j * rng.normal(size=size))

    s_c, s_e, noise = cn(n), cn(n), cn(n, SYS.noise_w)
    y0 = (np.conj(h_w) @ w_e) * s_e + noise
    y1 = (np.conj(h_w) @ w_c) * s_c + (np.conj(h_w) @ w_e) * s_e + noise
    p_fa = np.mean(np.abs(y0) ** 2 > tau)
    p_md = np.mean(np.abs(y1) ** 2 <= tau)
    assert p_fa + p_md == pytest.approx(float(detection_error(np.float64(rho))), abs=0.01)


# ---- one slot, batched, two backends ---------------------------------------------------------


def _random_slots(rng: np.random.Generator, b: int) -> tuple[np.ndarray, ...]:
    xy = rng.uniform(0, 300, size=(b, 2))
    x = np.sort(rng.uniform(0, 1, size=(b, 5)), axis=-1)
    w_c = rng.normal(size=(b, 5)) + 1j * rng.normal(size=(b, 5))
    w_e = rng.normal(size=(b, 5)) + 1j * rng.normal(size=(b, 5))
    v = rng.uniform(-20, 20, size=(b, 2))
    return xy, x, 0.1 * w_c, 0.2 * w_e, v


def test_slot_metrics_by_hand_complex_arithmetic() -> None:
    rng = np.random.default_rng(7)
    xy, x, w_c, w_e, v = (a[0] for a in _random_slots(rng, 1))
    m = slot_metrics(SYS, xy, x, w_c, w_e, v)
    h = channels(SYS, xy, x)
    gc = np.abs(np.conj(h) @ w_c) ** 2
    ge = np.abs(np.conj(h) @ w_e) ** 2
    np.testing.assert_allclose(m.harvested_energy, 0.6 * (gc[:4] + ge[:4]), rtol=1e-12)
    assert float(m.covert_rate) == pytest.approx(math.log2(1 + gc[4] / (ge[4] + SYS.noise_w)), rel=1e-12)
    rho = gc[5] / (ge[5] + SYS.noise_w)
    assert float(m.warden_ratio) == pytest.approx(rho, rel=1e-12)
    assert float(m.detection_error) == pytest.approx(_printed_xi_star(rho), rel=1e-9)
    assert bool(m.covert_ok) == (_printed_xi_star(rho) >= 0.9)
    speed = float(np.hypot(*v))
    assert float(m.propulsion_energy) == pytest.approx(
        float(propulsion_power(np.float64(speed**2), UavPower())), rel=1e-12
    )


def test_slot_metrics_batched_over_1e5_slots_equals_one_by_one() -> None:
    rng = np.random.default_rng(0)
    b = 100_000
    xy, x, w_c, w_e, v = _random_slots(rng, b)
    m = slot_metrics(SYS, xy, x, w_c, w_e, v)
    assert m.harvested_energy.shape == (b, 4) and m.covert_rate.shape == (b,)
    for i in rng.choice(b, size=20, replace=False):
        one = slot_metrics(SYS, xy[i], x[i], w_c[i], w_e[i], v[i])
        for field in one._fields:
            np.testing.assert_allclose(getattr(m, field)[i], getattr(one, field), rtol=1e-12)
    # arbitrary leading batch shape
    m2 = slot_metrics(
        SYS,
        xy[:12].reshape(3, 4, 2),
        x[:12].reshape(3, 4, 5),
        w_c[:12].reshape(3, 4, 5),
        w_e[:12].reshape(3, 4, 5),
        v[:12].reshape(3, 4, 2),
    )
    np.testing.assert_allclose(m2.covert_rate.reshape(-1), m.covert_rate[:12], rtol=1e-12)


def test_torch_backend_matches_numpy_and_differentiates() -> None:
    rng = np.random.default_rng(3)
    arrays = _random_slots(rng, 64)
    m_np = slot_metrics(SYS, *arrays)
    t = [torch.tensor(a) for a in arrays]
    t[0].requires_grad_(True)
    m_t = slot_metrics(SYS, *t)
    for field in m_np._fields:
        np.testing.assert_allclose(np.asarray(getattr(m_t, field).detach()), getattr(m_np, field), rtol=1e-12)
    m_t.covert_rate.sum().backward()
    assert t[0].grad is not None and torch.isfinite(t[0].grad).all()


def test_gradients_are_finite_at_hover_and_right_above_an_entity() -> None:
    from uavma.model.config import UavPower
    from uavma.model.physics import propulsion_energy

    v = torch.zeros(4, 2, dtype=torch.float64, requires_grad=True)
    propulsion_energy(v, 1.0, UavPower()).sum().backward()
    assert torch.equal(v.grad, torch.zeros_like(v))  # P(V) is even in V: zero slope at hover
    xy = torch.tensor(SYS.entity_xy[:1].copy(), requires_grad=True)  # right above IoT node 0
    x = torch.tensor([[0.0, 0.1, 0.2, 0.4, 0.7]], dtype=torch.float64)
    w = torch.full((1, 5), 0.3 + 0.1j, dtype=torch.complex128)
    m = slot_metrics(SYS, xy, x, w, w, torch.zeros(1, 2, dtype=torch.float64))
    (m.harvested_energy.sum() + m.covert_rate.sum()).backward()
    assert torch.isfinite(xy.grad).all()


@pytest.mark.parametrize("dtype", [np.float64, np.float32])
def test_component_and_stack_last_are_the_plain_indexing_and_stacking(dtype) -> None:
    """The single-sample shortcuts of ``uavma.model._array`` give the same numbers and dtype as
    ``a[..., k]`` and ``np.stack(..., axis=-1)``, for one sample (NumPy scalars), for a batch and
    for torch tensors."""
    from array_api_compat import array_namespace

    from uavma.model._array import NUMPY, component, stack_last

    rng = np.random.default_rng(0)
    for a in (rng.standard_normal(3).astype(dtype), rng.standard_normal((4, 3)).astype(dtype)):
        parts = [component(a, k) for k in range(3)] + [a[..., 0] * a[..., 1]]  # scalars (one sample) or (4,) arrays
        got, want = (
            stack_last(parts, NUMPY),
            np.stack([a[..., 0], a[..., 1], a[..., 2], a[..., 0] * a[..., 1]], axis=-1),
        )
        assert got.dtype == want.dtype and got.shape == want.shape and np.array_equal(got, want)
        if a.ndim == 1:
            # NumPy scalars, not 0-d arrays
            assert all(np.ndim(x) == 0 and not isinstance(x, np.ndarray) for x in parts[:3])
    t = torch.tensor(rng.standard_normal((4, 3)))
    assert torch.equal(stack_last([component(t, 0), component(t, 2)], array_namespace(t)), t[:, [0, 2]])
