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
                    tol: float = 1e-7, max_cells: int = 4_000_000) -> np.ndarray:
    """Per slot, the maximum of ``rho / rho_max`` over the disc's bound model (gain ``g_max`` at every
    cosine of ``[c_lo, c_hi]``), certified to the factor ``1 + tol``: ``rho <= B`` wherever
    ``F(c) = g |a^H w_c|^2 - B (g |a^H w_e|^2 + sigma^2) <= 0``, a trigonometric polynomial in ``c``
    whose slope is at most ``K = g k sum_{n,m} |x_n - x_m| |w_c,n w_c,m^* - B w_e,n w_e,m^*|``, so on a
    cell between two evaluated cosines ``F <= (F(a) + F(b)) / 2 + K (b - a) / 2``.  And ``|a^H w|``
    changes by at most ``k sum_n |x_n - x_0| |w_n|`` per unit of cosine, which bounds ``|a^H w_c|`` from
    above and ``|a^H w_e|`` from below on the cell.  With ``B`` the best value found times ``1 + tol``,
    every cell where neither bound proves ``rho <= B`` is halved until none is (the first bound settles
    a flat ratio, the second a narrow peak at a null of the masking).
    (First order and vectorized: it shares nothing with the solvers' compiled search.)  A slot whose
    open cells would exceed ``max_cells`` is reported as NaN, not certified."""
    from uavma.model.physics import SystemModel, beam_gains, max_covert_ratio, steering_phase, warden_disc

    system = SystemModel.from_config(config)
    rho_max = max_covert_ratio(config.radio.covertness)
    k = 2.0 * np.pi / system.wavelength
    gain, lo, hi = (np.asarray(v) for v in warden_disc(system, xy[: len(w_c)], xp=np))
    noise = system.noise_w
    out = np.empty(len(w_c))

    def gains(t: int, c: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return beam_gains(np.ones(len(c)), steering_phase(antenna_x[t], c, system.wavelength), w_c[t], w_e[t], xp=np)

    def ratio(g: float, lc: np.ndarray, le: np.ndarray) -> float:
        return float((g * lc / (g * le + noise)).max(initial=0.0))

    for t in range(len(w_c)):
        g = float(gain[t])
        arms = k * np.abs(antenna_x[t][:, None] - antenna_x[t][None, :])
        outer_c, outer_e = np.outer(w_c[t], w_c[t].conj()), np.outer(w_e[t], w_e[t].conj())
        arm = k * np.abs(antenna_x[t] - 0.5 * (antenna_x[t].min() + antenna_x[t].max()))
        slope_c, slope_e = float(arm @ np.abs(w_c[t])), float(arm @ np.abs(w_e[t]))
        c = np.linspace(lo[t], hi[t], 4097)
        lc, le = gains(t, c)
        best = ratio(g, lc, le)
        a, b, lca, lcb, lea, leb = c[:-1], c[1:], lc[:-1], lc[1:], le[:-1], le[1:]
        while a.size:
            bound = best * (1.0 + tol)
            slope = g * float((arms * np.abs(outer_c - bound * outer_e)).sum())
            fa = g * lca - bound * (g * lea + noise)
            fb = g * lcb - bound * (g * leb + noise)
            # the amplitudes' own slopes bound a narrow peak (a null of the masking) sooner
            up = np.maximum(np.sqrt(lca), np.sqrt(lcb)) + slope_c * 0.5 * (b - a)
            low = np.maximum(np.minimum(np.sqrt(lea), np.sqrt(leb)) - slope_e * 0.5 * (b - a), 0.0)
            open_ = (0.5 * (fa + fb) + slope * 0.5 * (b - a) > 0.0) & (g * up**2 > bound * (g * low**2 + noise))
            open_ &= b - a > 2e-15
            a, b, lca, lcb, lea, leb = (v[open_] for v in (a, b, lca, lcb, lea, leb))
            if 2 * a.size > max_cells:
                best = float("nan")
                break
            mid = 0.5 * (a + b)
            lcm, lem = gains(t, mid)
            best = max(best, ratio(g, lcm, lem))
            a, b = np.concatenate([a, mid]), np.concatenate([mid, b])
            lca, lcb = np.concatenate([lca, lcm]), np.concatenate([lcm, lcb])
            lea, leb = np.concatenate([lea, lem]), np.concatenate([lem, leb])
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


def uncertified(values: np.ndarray) -> str:
    count = int(np.isnan(values).sum())
    return f" ({count} slots not certified)" if count else ""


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
            f"{np.nanmax(certified, initial=0.0):.7f}{uncertified(certified)} | {int((certified > 1.0).sum())} |",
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
