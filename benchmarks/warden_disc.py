"""Dense check of the worst-case covertness over an uncertain Warden (docs/model.md).

Two modes:

- for each radius of ``--radii``, uniformly random actions run through the feasible layer
  (``action.layer: feasible``, ``scenario.warden_radius: R``) for ``--episodes`` episodes;
- with ``--plans FOLDER...``, the saved missions themselves (anything ``uavma animate`` takes: a
  Planner folder, a run folder with ``eval/``, an evaluation folder), each with the Warden radius
  of its own ``config.yaml``; ``--plans-under DIR`` takes every ``plan.npz`` below DIR.

In every slot the Warden's ``rho`` is evaluated at ``--points`` random positions of its disc, each
with its own exact geometry (nothing of the model's worst-case bound), and the largest
``rho / rho_max`` is reported (covert for every checked position iff it is <= 1).

With ``--plans``/``--plans-under`` a second, certified column: the maximum of ``rho / rho_max`` over
the whole disc in the bound model that defines the covert constraint (``physics.warden_disc``: the
disc's largest gain at every cosine of its range), found by branch and bound over the cosine
independently of the solvers' search (:func:`certified_worst`), with the number of slots above 1.
Random points can miss a narrow peak of the ratio; this cannot.

Usage::

    python benchmarks/warden_disc.py [--radii 5,20,50] [--episodes 3] [--points 20000] [--steering paper]
    python benchmarks/warden_disc.py --plans-under runs/sweep-warden [--points 20000]
"""

from __future__ import annotations

import argparse
import dataclasses
import time
from pathlib import Path

import numpy as np


def worst_ratio(config, xy: np.ndarray, antenna_x: np.ndarray, w_c: np.ndarray, w_e: np.ndarray, points: int,
                rng: np.random.Generator) -> float:
    """The largest ``rho / rho_max`` over ``points`` random Warden positions of the disc, per slot
    of the mission flown from way-points ``xy`` (T+1, 2), maximized over the slots."""
    from uavma.model.physics import (
        SystemModel,
        beam_gains,
        geometry,
        max_covert_ratio,
        steering_phase,
    )

    system = SystemModel.from_config(config)
    rho_max = max_covert_ratio(config.radio.covertness)
    radius = config.scenario.warden_radius
    worst = 0.0
    for t in range(len(w_c)):
        r = radius * np.sqrt(rng.uniform(0, 1, points))
        theta = rng.uniform(0, 2 * np.pi, points)
        pts = np.asarray(config.scenario.warden) + np.stack([r * np.cos(theta), r * np.sin(theta)], axis=1)
        probe = dataclasses.replace(
            system, entity_xy=pts, exponent=np.full(len(pts), system.exponent[system.warden_index])
        )
        gain, cosine = geometry(probe, xy[t], xp=np)
        g_c, g_e = beam_gains(gain, steering_phase(antenna_x[t], cosine, system.wavelength), w_c[t], w_e[t], xp=np)
        worst = max(worst, float((g_c / (g_e + system.noise_w)).max() / rho_max))
    return worst


def certified_worst(config, xy: np.ndarray, antenna_x: np.ndarray, w_c: np.ndarray, w_e: np.ndarray,
                    tol: float = 1e-9) -> np.ndarray:
    """Per slot, the maximum of ``rho / rho_max`` over the disc's bound model (gain ``g_max`` at every
    cosine of ``[c_lo, c_hi]``), certified to the factor ``1 + tol``: ``|a(c)^H w|`` changes by at most
    ``L = k sum_n |x_n - x_0| |w_n|`` per unit of cosine, so on a cell of half-width h between two
    evaluated cosines ``|a^H w_c| <= max(ends) + L_c h`` and ``|a^H w_e| >= min(ends) - L_e h``; every
    cell whose bound of rho exceeds the best value by more than ``1 + tol`` is halved until none is."""
    from uavma.model.physics import SystemModel, beam_gains, max_covert_ratio, steering_phase, warden_disc

    system = SystemModel.from_config(config)
    rho_max = max_covert_ratio(config.radio.covertness)
    k = 2.0 * np.pi / system.wavelength
    gain, lo, hi = (np.asarray(v) for v in warden_disc(system, xy[: len(w_c)], xp=np))
    out = np.empty(len(w_c))

    def amplitudes(t: int, c: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        leak, masking = beam_gains(np.ones(len(c)), steering_phase(antenna_x[t], c, system.wavelength),
                                   w_c[t], w_e[t], xp=np)
        return np.sqrt(leak), np.sqrt(masking)

    def ratio(g: float, sc: np.ndarray, se: np.ndarray) -> float:
        return float((g * sc**2 / (g * se**2 + system.noise_w)).max(initial=0.0))

    for t in range(len(w_c)):
        g = float(gain[t])
        arm = k * np.abs(antenna_x[t] - 0.5 * (antenna_x[t].min() + antenna_x[t].max()))
        slope_c, slope_e = float(arm @ np.abs(w_c[t])), float(arm @ np.abs(w_e[t]))
        c = np.linspace(lo[t], hi[t], 4097)
        sc, se = amplitudes(t, c)
        best = ratio(g, sc, se)
        a, b, ca, cb, ea, eb = c[:-1], c[1:], sc[:-1], sc[1:], se[:-1], se[1:]
        while a.size:
            half = 0.5 * (b - a)
            up = np.maximum(ca, cb) + slope_c * half
            low = np.maximum(np.minimum(ea, eb) - slope_e * half, 0.0)
            open_ = g * up**2 > best * (1.0 + tol) * (g * low**2 + system.noise_w)
            open_ &= half > 1e-15
            a, b, ca, cb, ea, eb, half = (v[open_] for v in (a, b, ca, cb, ea, eb, half))
            mid = a + half
            cm, em = amplitudes(t, mid)
            best = max(best, ratio(g, cm, em))
            a, b = np.concatenate([a, mid]), np.concatenate([mid, b])
            ca, cb = np.concatenate([ca, cm]), np.concatenate([cm, cb])
            ea, eb = np.concatenate([ea, em]), np.concatenate([em, eb])
        out[t] = best / rho_max
    return out


def check_random(args: argparse.Namespace) -> None:
    import uavma
    from uavma.env.rollout import run_episode

    print(
        "| radius (m) | episodes | covert violations (model) | worst rho / rho_max (dense check) | covert sum rate | "
        "ms per step |"
    )
    print("|---|---|---|---|---|---|")
    for radius in [float(r) for r in args.radii.split(",")]:
        config = uavma.Config().with_overrides(
            {"scenario.warden_radius": radius, "action.layer": "feasible", "radio.steering": args.steering}
        )
        env = uavma.make_env(config)
        rng = np.random.default_rng(0)
        t0 = time.perf_counter()
        episodes = [
            run_episode(env, lambda obs, rng=rng, dim=env.action_space.shape[0]: rng.uniform(-1, 1, dim), seed=i)
            for i in range(args.episodes)
        ]
        per_step = 1e3 * (time.perf_counter() - t0) / (args.episodes * config.scenario.slots)
        worst = max(
            worst_ratio(config, e.plan.position[:, :2], e.antenna_x, e.w_c, e.w_e, args.points, rng) for e in episodes
        )
        violations = sum(e.metrics["covert_violations"] for e in episodes)
        rate = float(np.mean([e.metrics["covert_sum_rate"] for e in episodes]))
        print(
            f"| {radius:g} | {args.episodes} | {violations} | {worst:.7f} | {rate:.1f} | {per_step:.1f} |", flush=True
        )


def check_plans(folders: list[Path], points: int) -> None:
    from uavma.reporting.maps import load_mission

    rng = np.random.default_rng(0)
    print("| mission | warden radius (m) | covertness | slots | worst rho / rho_max (dense check) | "
          "worst rho / rho_max (certified, bound model) | slots above 1 (certified) |")
    print("|---|---|---|---|---|---|---|")
    for folder in folders:
        m = load_mission(folder)
        s = m.config.scenario
        xy = np.asarray(s.start) + np.vstack([np.zeros((1, 2)), np.cumsum(m.velocity * s.slot_duration, axis=0)])
        worst = worst_ratio(m.config, xy, m.antenna_x, m.w_c, m.w_e, points, rng)
        certified = certified_worst(m.config, xy, m.antenna_x, m.w_c, m.w_e)
        print(
            f"| {folder} | {s.warden_radius:g} | {m.config.radio.covertness:g} | {len(m.w_c)} | {worst:.7f} | "
            f"{certified.max():.7f} | {int((certified > 1.0).sum())} |",
            flush=True,
        )


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--radii", default="5,20,50")
    parser.add_argument("--episodes", type=int, default=3)
    parser.add_argument("--points", type=int, default=20_000)
    parser.add_argument("--steering", default="paper", choices=["paper", "ula"])
    parser.add_argument(
        "--plans", nargs="*", type=Path, default=[], help="Mission folders to check instead of random actions."
    )
    parser.add_argument(
        "--plans-under", type=Path, default=None, help="Check every folder below this one holding a plan.npz."
    )
    args = parser.parse_args(argv)
    folders = list(args.plans)
    if args.plans_under is not None:
        folders += sorted(p.parent for p in args.plans_under.rglob("plan.npz"))
    if folders:
        check_plans(folders, args.points)
    else:
        check_random(args)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
