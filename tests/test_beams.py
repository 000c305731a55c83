"""The per-slot beam solver (SPEC §11, ``uavma.solve_beams``; docs/beams.md) against independent
expectations: a generic multi-start local solver of the unrestricted problem, brute force, weak
duality and the problem's structure."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st
from scipy.optimize import minimize

import uavma
from uavma import Config, ConfigError
from uavma.model.physics import COVERT_MARGIN, channels, max_covert_ratio, slot_metrics, warden_disc, worst_warden
from uavma.model.reward import RewardModel
from uavma.model.system import SystemModel
from uavma.solvers.beams import BeamSolver, power_split


def _config(seed: int, antennas: int, steering: str, radius: float = 0.0, **overrides) -> Config:
    rng = np.random.default_rng(seed)
    points = rng.uniform(10.0, 290.0, (6, 2)).round(1).tolist()
    length = max(1.0, (antennas - 1) * 0.0625 * 1.5)
    return Config().with_overrides({"radio.antennas": antennas, "radio.array_length": length,
                                    "radio.steering": steering, "scenario.iot_nodes": points[:4],
                                    "scenario.covert_user": points[4], "scenario.warden": points[5],
                                    "scenario.warden_radius": radius, **overrides})


def _slots(config: Config, k: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """k random UAV positions and feasible antenna positions."""
    rng = np.random.default_rng(seed)
    n, r = config.radio.antennas, config.radio
    free = r.array_length - (n - 1) * r.wavelength / 2
    spacing = r.wavelength / 2 + rng.dirichlet(np.ones(n), k)[:, : n - 1] * free * rng.uniform(0, 1, (k, 1))
    return rng.uniform(0.0, 300.0, (k, 2)), np.concatenate([np.zeros((k, 1)), np.cumsum(spacing, axis=1)], axis=1)


def _weights(config: Config) -> tuple[float, float]:
    rm = RewardModel.from_config(config)
    r = config.radio
    return (
        config.reward.w_energy * r.eh_efficiency * config.scenario.slot_duration / rm.energy_ref,
        config.reward.w_rate / rm.rate_ref,
    )


def _value(config: Config, uav_xy: np.ndarray, antenna_x: np.ndarray, w_c: np.ndarray, w_e: np.ndarray) -> np.ndarray:
    """The slot's energy and rate terms of the objective, by the physics."""
    system = SystemModel.from_config(config)
    slot = slot_metrics(system, uav_xy, antenna_x, w_c, w_e, np.zeros_like(uav_xy), xp=np)
    return RewardModel.from_config(config).objective(slot.harvested_energy.sum(-1), slot.covert_rate, 0.0)


def _reference(
    config: Config, uav_xy: np.ndarray, antenna_x: np.ndarray, starts: int = 8
) -> tuple[np.ndarray, np.ndarray]:
    """A generic solve of the *unrestricted* problem (the energy beam may interfere): SLSQP from
    random starts over w_c, w_e in a basis where the Warden's and the user's received amplitudes are
    O(1) coordinates, the covert constraint on 64 directions of the Warden's disc (one if radius 0);
    the best start, scaled onto the exact covert set by the physics' own worst case."""
    system = SystemModel.from_config(config)
    a_e, a_r = _weights(config)
    p, noise = system.max_power_w, system.noise_w
    rho = max_covert_ratio(system.covertness) * (1.0 - COVERT_MARGIN)
    h = np.asarray(channels(system, uav_xy, antenna_x, xp=np)) * math.sqrt(p / noise)  # SNR per unit power
    n = h.shape[-1]
    nodes, h_c = h[: system.num_iot], h[system.covert_index]
    gain, lo, hi = warden_disc(system, uav_xy, xp=np)
    cosines = np.linspace(lo, hi, 64) if system.warden_radius > 0 else np.array([lo])
    # (J, N)
    wardens = math.sqrt(gain * p / noise) * np.exp(2j * math.pi / system.wavelength * np.outer(cosines, antenna_x))

    def unit(v):
        return v / np.linalg.norm(v)

    def complement(v):
        q, _ = np.linalg.qr(np.column_stack([v, np.eye(n)]))
        return q[:, 1:n]

    h_w = wardens[len(wardens) // 2]
    b_w, b_c = complement(h_w), complement(h_c)

    def unpack(z):
        zc, ze = z[:n] + 1j * z[n : 2 * n], z[2 * n : 3 * n] + 1j * z[3 * n :]
        return b_w @ zc[:-1] + zc[-1] * unit(h_w) / np.linalg.norm(h_w), b_c @ ze[:-1] + ze[-1] * unit(
            h_c
        ) / np.linalg.norm(h_c)

    def value(w_c, w_e):
        energy = (np.abs(nodes.conj() @ w_c) ** 2).sum() + (np.abs(nodes.conj() @ w_e) ** 2).sum()
        return a_e * noise * energy + a_r * math.log2(1 + abs(h_c.conj() @ w_c) ** 2 / (abs(h_c.conj() @ w_e) ** 2 + 1))

    def power(z):
        w_c, w_e = unpack(z)
        return 1.0 - np.vdot(w_c, w_c).real - np.vdot(w_e, w_e).real

    def covert(z):
        w_c, w_e = unpack(z)
        masking = np.abs(wardens.conj() @ w_e) ** 2 + 1
        return (rho * masking - np.abs(wardens.conj() @ w_c) ** 2) / masking

    rng = np.random.default_rng(0)
    best = None
    for _ in range(starts):
        z0 = (
            rng.standard_normal(4 * n)
            * np.r_[np.ones(n - 1), 0.3, np.ones(n - 1), 0.3, np.ones(n - 1), 0.01, np.ones(n - 1), 0.01]
        )
        z0 /= math.sqrt(max(1.0 - power(z0), 1e-12))
        r = minimize(
            lambda z: -value(*unpack(z)),
            z0,
            method="SLSQP",
            constraints=[{"type": "ineq", "fun": power}, {"type": "ineq", "fun": covert}],
            options={"maxiter": 400, "ftol": 1e-13},
        )
        w_c, w_e = _made_feasible(system, uav_xy, antenna_x, *(math.sqrt(p) * w for w in unpack(r.x)), rho)
        found = float(_value(config, uav_xy, antenna_x, w_c, w_e))
        if best is None or found > best[0]:
            best = (found, w_c, w_e)
    return best[1], best[2]


def _made_feasible(system: SystemModel, uav_xy, antenna_x, w_c, w_e, rho: float) -> tuple[np.ndarray, np.ndarray]:
    """``w_c, w_e`` scaled into the power budget, then ``w_c`` scaled down until covert over the
    disc by the physics' own worst case: every start of the reference gives a feasible point."""
    scale = math.sqrt(min(1.0, system.max_power_w / max(np.vdot(w_c, w_c).real + np.vdot(w_e, w_e).real, 1e-300)))
    w_c, w_e = w_c * scale, w_e * scale
    worst, _ = worst_warden(system, uav_xy, antenna_x, w_c, w_e, xp=np)
    return w_c * math.sqrt(min(1.0, rho / float(worst))), w_e


def _against_reference(seed: int, antennas: int, steering: str, radius: float) -> tuple[float, float, object]:
    config = _config(seed, antennas, steering, radius)
    uav_xy, antenna_x = _slots(config, 1, seed)
    system = SystemModel.from_config(config)
    sol = BeamSolver.from_config(config)(system, uav_xy, antenna_x)
    ours = _value(config, uav_xy, antenna_x, sol.w_c, sol.w_e)[0]
    w_c, w_e = _reference(config, uav_xy[0], antenna_x[0])
    reference = float(_value(config, uav_xy[0], antenna_x[0], w_c, w_e))
    # the certificate bounds the problem with the energy beam off the user; the unrestricted one may
    # do better by the tiny interference that pays (measured: 3.1e-6 of the value at most, on the
    # example below; at most 1.2e-7 on 60 random slots)
    assert reference <= sol.bound[0] * (1.0 + 1e-5)
    assert sol.value[0] == pytest.approx(ours, rel=1e-9)  # and the reported value is the physics'
    return ours, reference, sol


@settings(max_examples=5, deadline=None)
@given(seed=st.integers(0, 10**6), antennas=st.integers(4, 8), steering=st.sampled_from(["paper", "ula"]))
@example(seed=150, antennas=5, steering="paper")  # where interference with the user pays most (docs/beams.md)
def test_solver_reaches_the_independent_multistart_optimum(seed, antennas, steering) -> None:
    ours, reference, sol = _against_reference(seed, antennas, steering, 0.0)
    assert ours >= (1.0 - 5e-3) * reference  # SPEC §11: within 0.5 % of the optimum
    assert sol.value[0] >= (1.0 - 1e-6) * sol.bound[0]  # the certificate is tight: the optimum is known to 1e-6


@settings(max_examples=2, deadline=None)
@given(seed=st.integers(0, 10**6), antennas=st.integers(4, 8), steering=st.sampled_from(["paper", "ula"]),
       radius=st.sampled_from([15.0, 25.0]))
@example(seed=33585, antennas=7, steering="ula", radius=25.0)  # the one-direction candidates reach 0.89 of it
def test_solver_over_the_warden_disc_against_the_multistart_solve(seed, antennas, steering, radius) -> None:
    """Over a disc the optimum can keep several Warden directions active, and the certificate can
    stay open: the local ascent from the best candidate must still reach the reference's optimum
    (docs/beams.md gives the measured distribution)."""
    ours, reference, _ = _against_reference(seed, antennas, steering, radius)
    assert ours >= (1.0 - 5e-3) * reference  # SPEC §11: within 0.5 % of the optimum, over the disc too


@settings(max_examples=30, deadline=None)
@given(
    seed=st.integers(0, 10**6),
    antennas=st.integers(1, 8),
    steering=st.sampled_from(["paper", "ula"]),
    radius=st.sampled_from([0.0, 0.0, 25.0]),
    covertness=st.sampled_from([0.01, 0.1, 0.5]),
    noise=st.sampled_from([-140.0, -100.0, -60.0]),
)
def test_every_slot_is_feasible_and_interference_free(seed, antennas, steering, radius, covertness, noise) -> None:
    config = _config(seed, antennas, steering, radius, **{"radio.covertness": covertness, "radio.noise_dbm": noise})
    uav_xy, antenna_x = _slots(config, 4 if radius else 16, seed)
    system = SystemModel.from_config(config)
    w_c, w_e = uavma.solve_beams(config, uav_xy, antenna_x)
    power = (np.abs(w_c) ** 2).sum(-1) + (np.abs(w_e) ** 2).sum(-1)
    assert np.all(power <= system.max_power_w * (1 + 1e-12))
    slot = slot_metrics(system, uav_xy, antenna_x, w_c, w_e, np.zeros_like(uav_xy), xp=np)
    assert slot.covert_ok.all()  # over the Warden's disc when the radius is > 0
    h_c = np.asarray(channels(system, uav_xy, antenna_x, xp=np))[:, system.covert_index]
    assert np.all(np.abs((h_c.conj() * w_e).sum(-1)) ** 2 <= 1e-9 * system.noise_w)


@settings(max_examples=4, deadline=None)
@given(seed=st.integers(0, 10**6), antennas=st.integers(2, 8), steering=st.sampled_from(["paper", "ula"]))
def test_the_disc_ascent_never_loses_and_stays_feasible(seed, antennas, steering) -> None:
    """The ascent (docs/beams.md, method 6) starts from the one-direction candidate: with it each
    slot is at least as good (by the physics' value) and still covert over the disc and within
    the power budget; without it (the Planner's gradient steps) the candidate is feasible too."""
    config = _config(seed, antennas, steering, 25.0)
    uav_xy, antenna_x = _slots(config, 4, seed)
    system = SystemModel.from_config(config)
    solver = BeamSolver.from_config(config)
    found = {polish: dataclasses.replace(solver, polish=polish)(system, uav_xy, antenna_x) for polish in (False, True)}
    for sol in found.values():
        slot = slot_metrics(system, uav_xy, antenna_x, sol.w_c, sol.w_e, np.zeros_like(uav_xy), xp=np)
        assert slot.covert_ok.all()
        power = (np.abs(sol.w_c) ** 2).sum(-1) + (np.abs(sol.w_e) ** 2).sum(-1)
        assert np.all(power <= system.max_power_w * (1 + 1e-12))
    with_ascent, without = (_value(config, uav_xy, antenna_x, found[p].w_c, found[p].w_e) for p in (True, False))
    assert np.all(with_ascent >= without * (1.0 - 1e-12))
    assert np.all(found[True].bound >= with_ascent * (1.0 - 1e-9))  # the relaxations' bound still bounds it


def test_batched_equals_one_slot_at_a_time() -> None:
    config = _config(3, 6, "ula", 10.0)
    uav_xy, antenna_x = _slots(config, 12, 3)
    system = SystemModel.from_config(config)
    solver = BeamSolver.from_config(config)
    batch = solver(system, uav_xy.reshape(3, 4, 2), antenna_x.reshape(3, 4, 6))  # any leading shape
    assert batch.w_c.shape == batch.w_e.shape == (3, 4, 6) and batch.value.shape == (3, 4)
    for i in range(12):
        one = solver(system, uav_xy[i], antenna_x[i])
        np.testing.assert_allclose(one.w_c, batch.w_c.reshape(12, 6)[i], rtol=0, atol=1e-15)
        np.testing.assert_allclose(one.w_e, batch.w_e.reshape(12, 6)[i], rtol=0, atol=1e-15)


@settings(max_examples=200, deadline=None)
@given(
    e_c=st.floats(0, 50),
    e_e=st.floats(0, 50),
    snr=st.floats(1e-3, 1e10),
    leak=st.floats(0, 1e9),
    masking=st.floats(0, 1e9),
    rho=st.floats(0.01, 3),
)
def test_power_split_is_the_best_covert_share(e_c, e_e, snr, leak, masking, rho) -> None:
    share, value = power_split(
        np.float64(e_c), np.float64(e_e), np.float64(snr), np.float64(leak), np.float64(masking), rho
    )
    # the constraint p leak <= rho ((1 - p) masking + 1), written as p (leak + rho masking) <= rho (masking + 1):
    # the same inequality without the cancellation in (1 - p) masking when p is near 1 and masking is large
    assert 0 <= share <= 1 and share * (leak + rho * masking) <= rho * (masking + 1) * (1 + 1e-12)
    grid = np.linspace(0.0, 1.0, 20001)
    allowed = grid[grid * leak <= rho * ((1 - grid) * masking + 1)]
    brute = (allowed * e_c + (1 - allowed) * e_e + np.log1p(allowed * snr)).max()
    assert value >= brute - 1e-9 * max(1.0, abs(brute))
    assert value == pytest.approx(share * e_c + (1 - share) * e_e + math.log1p(share * snr), rel=1e-12)


def test_the_bound_holds_for_random_feasible_beams() -> None:
    """Weak duality: no feasible beams beat the certificate (random directions and power splits,
    scaled onto the covert set)."""
    config = _config(11, 5, "paper")
    uav_xy, antenna_x = _slots(config, 8, 11)
    system = SystemModel.from_config(config)
    sol = BeamSolver.from_config(config)(system, uav_xy, antenna_x)
    rng = np.random.default_rng(0)
    rho = max_covert_ratio(system.covertness)
    for _ in range(50):
        w = rng.standard_normal((8, 2, 5)) + 1j * rng.standard_normal((8, 2, 5))
        w *= math.sqrt(system.max_power_w) / np.linalg.norm(w.reshape(8, -1), axis=-1)[:, None, None]
        w_c, w_e = w[:, 0], w[:, 1]
        worst, _ = worst_warden(system, uav_xy, antenna_x, w_c, w_e, xp=np)
        w_c = w_c * np.sqrt(np.minimum(1.0, rho / worst))[:, None]
        assert np.all(_value(config, uav_xy, antenna_x, w_c, w_e) <= sol.bound)


def test_the_structure_the_method_relies_on() -> None:
    """On the preset: full power, the energy beam nulled at the user, the covert constraint active,
    and the returned multipliers make the covert beam stationary (the KKT conditions the Planner's
    envelope gradient uses)."""
    config = Config()
    uav_xy, antenna_x = _slots(config, 32, 5)
    system = SystemModel.from_config(config)
    sol = BeamSolver.from_config(config)(system, uav_xy, antenna_x)
    power = (np.abs(sol.w_c) ** 2).sum(-1) + (np.abs(sol.w_e) ** 2).sum(-1)
    np.testing.assert_allclose(power, system.max_power_w, rtol=1e-12)
    slot = slot_metrics(system, uav_xy, antenna_x, sol.w_c, sol.w_e, np.zeros_like(uav_xy), xp=np)
    target = max_covert_ratio(system.covertness) * (1 - COVERT_MARGIN)
    np.testing.assert_allclose(slot.warden_ratio, target, rtol=1e-9)
    np.testing.assert_array_less(sol.bound - sol.value, 1e-6 * sol.value)
    # stationarity of w_c: (a_E R + a_R/ln2 H_c/(sigma^2 + S) - price H_w) w_c = nu w_c
    a_e, a_r = _weights(config)
    h = np.asarray(channels(system, uav_xy, antenna_x, xp=np))
    h_c, h_w, nodes = h[:, system.covert_index], h[:, system.warden_index], h[:, : system.num_iot]
    zeta0 = np.abs((h_w.conj() * sol.w_e).sum(-1)) ** 2 + system.noise_w
    price = sol.warden_price / zeta0
    for i in range(32):
        w = sol.w_c[i]
        signal = abs(h_c[i].conj() @ w) ** 2
        m = (
            a_e * nodes[i].T @ nodes[i].conj()
            + a_r / math.log(2) * np.outer(h_c[i], h_c[i].conj()) / (system.noise_w + signal)
            - price[i] * np.outer(h_w[i], h_w[i].conj())
        )
        mw = m @ w
        nu = (w.conj() @ mw).real / (w.conj() @ w).real
        assert np.linalg.norm(mw - nu * w) <= 1e-4 * np.linalg.norm(mw)


def test_degenerate_problems() -> None:
    # one antenna: no energy beam can avoid the covert user; the covert beam alone, covert
    config = _config(2, 1, "paper")
    uav_xy, antenna_x = _slots(config, 4, 2)
    w_c, w_e = uavma.solve_beams(config, uav_xy, antenna_x)
    assert (
        np.all(w_e == 0)
        and slot_metrics(
            SystemModel.from_config(config), uav_xy, antenna_x, w_c, w_e, np.zeros_like(uav_xy), xp=np
        ).covert_ok.all()
    )
    # energy only: one beam on the nodes' strongest direction, the whole power
    config = _config(2, 5, "ula", **{"reward.w_rate": 0.0})
    uav_xy, antenna_x = _slots(config, 4, 2)
    system = SystemModel.from_config(config)
    sol = BeamSolver.from_config(config)(system, uav_xy, antenna_x)
    h = np.asarray(channels(system, uav_xy, antenna_x, xp=np))[:, : system.num_iot]
    top = np.linalg.eigvalsh(np.swapaxes(h, -1, -2) @ h.conj())[:, -1]
    np.testing.assert_allclose(sol.value, _weights(config)[0] * system.max_power_w * top, rtol=1e-12)
    # ... over a Warden's disc too: no covert beam, nothing for the Warden to hear
    disc = _config(2, 5, "ula", 25.0, **{"reward.w_rate": 0.0})
    on_disc = BeamSolver.from_config(disc)(SystemModel.from_config(disc), uav_xy, antenna_x)
    assert np.all(on_disc.w_c == 0)
    np.testing.assert_allclose(on_disc.value, sol.value, rtol=1e-12)
    # rate only, and a Warden on the covert user: covert user's SINR = the Warden's rho at best
    config = _config(4, 5, "paper", **{"reward.w_energy": 0.0})
    uav_xy, antenna_x = _slots(config, 1, 4)
    w_c, w_e = uavma.solve_beams(config, uav_xy, antenna_x)
    assert _value(config, uav_xy, antenna_x, w_c, w_e)[0] >= (1 - 5e-3) * float(
        _value(config, uav_xy[0], antenna_x[0], *_reference(config, uav_xy[0], antenna_x[0]))
    )
    on_user = _config(4, 5, "paper", **{"scenario.warden": _config(4, 5, "paper").scenario.covert_user})
    w_c, w_e = uavma.solve_beams(on_user, uav_xy, antenna_x)
    slot = slot_metrics(SystemModel.from_config(on_user), uav_xy, antenna_x, w_c, w_e, np.zeros_like(uav_xy), xp=np)
    assert (
        slot.covert_ok.all() and slot.covert_rate[0] <= math.log2(1 + max_covert_ratio(on_user.radio.covertness)) + 1e-9
    )


def test_negative_weights_are_refused() -> None:
    with pytest.raises(ConfigError, match="reward.w_energy: must be >= 0"):
        BeamSolver.from_config(Config().with_overrides({"reward.w_energy": -1.0}))
    with pytest.raises(ConfigError, match="reward.w_rate: must be >= 0 with action.layer: solved"):
        Config().with_overrides({"action.layer": "solved", "reward.w_rate": -1.0})
