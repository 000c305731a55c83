"""Dense check of the worst-case covertness over an uncertain Warden (docs/model.md).

For each radius, uniformly random actions run through the feasible layer (``action.layer:
feasible``, ``scenario.warden_radius: R``) for ``--episodes`` episodes; in every slot the Warden's
``rho`` is then evaluated at ``--points`` random positions of its disc, each with its own exact
geometry (nothing of the model's worst-case bound), and the largest ``rho / rho_max`` is reported
with the episodes' covert sum rate and the time per environment step.

Usage::

    python benchmarks/warden_disc.py [--radii 5,20,50] [--episodes 3] [--points 20000] [--steering paper]
"""

from __future__ import annotations

import argparse
import dataclasses
import time

import numpy as np


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--radii", default="5,20,50")
    parser.add_argument("--episodes", type=int, default=3)
    parser.add_argument("--points", type=int, default=20_000)
    parser.add_argument("--steering", default="paper", choices=["paper", "ula"])
    args = parser.parse_args(argv)

    import uavma
    from uavma.model.physics import SystemModel, beam_gains, geometry, max_covert_ratio, steering_phase
    from uavma.rollout import run_episode

    rho_max = max_covert_ratio(uavma.Config().radio.covertness)
    print("| radius (m) | episodes | covert violations (model) | worst rho / rho_max (dense check) | covert sum rate | ms per step |")
    print("|---|---|---|---|---|---|")
    for radius in [float(r) for r in args.radii.split(",")]:
        config = uavma.Config().with_overrides({"scenario.warden_radius": radius, "action.layer": "feasible", "radio.steering": args.steering})
        env = uavma.make_env(config)
        rng = np.random.default_rng(0)
        t0 = time.perf_counter()
        episodes = [run_episode(env, lambda obs: rng.uniform(-1, 1, env.action_space.shape[0]), seed=i) for i in range(args.episodes)]
        per_step = 1e3 * (time.perf_counter() - t0) / (args.episodes * config.scenario.slots)
        system = SystemModel.from_config(config)
        worst = 0.0
        for e in episodes:
            for t in range(config.scenario.slots):
                r = radius * np.sqrt(rng.uniform(0, 1, args.points))
                theta = rng.uniform(0, 2 * np.pi, args.points)
                pts = np.asarray(config.scenario.warden) + np.stack([r * np.cos(theta), r * np.sin(theta)], axis=1)
                probe = dataclasses.replace(system, entity_xy=pts, exponent=np.full(len(pts), system.exponent[system.warden_index]))
                gain, cosine = geometry(probe, e.plan.position[t, :2], xp=np)
                g_c, g_e = beam_gains(gain, steering_phase(e.antenna_x[t], cosine, system.wavelength), e.w_c[t], e.w_e[t], xp=np)
                worst = max(worst, float((g_c / (g_e + system.noise_w)).max() / rho_max))
        violations = sum(e.metrics["covert_violations"] for e in episodes)
        rate = float(np.mean([e.metrics["covert_sum_rate"] for e in episodes]))
        print(f"| {radius:g} | {args.episodes} | {violations} | {worst:.7f} | {rate:.1f} | {per_step:.1f} |", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
