"""Learned g + DP's decision time per slot on the held-out layouts, the first slot's planning included
(docs/generalization.md).

Usage::

    python benchmarks/decision_time.py [--model RUN_DIR] [--grid 5] [--warden-radius-max 30]

With ``--model`` the fitted slot model of a ``uavma imitate``/``generalize`` run folder
(``runs/learned_g_dp/seed0``); without it a network of the default architecture, freshly
initialized: a decision costs the same arithmetic whatever the weights (the program's moves may
differ).  Each held-out layout's mission is flown once under ``path``; every slot is timed as the
deployment makes it, online: the policy's action (on the first slot: predicting ``g`` on the grid
and solving the program) and that slot's ``solve_slot``.  One core, one torch and one BLAS thread.  Also printed: the
whole mission computed before take-off (the first slot's planning and every slot's ``solve_slot``), after
which each slot's decision is reading the plan.
``--warden-radius-max R`` (untrained network only; a model brings its config): layouts with a
Warden radius of their own in [0, R] m, the held-out set's radii, each slot's ``solve_slot`` over
that layout's disc.
"""

from __future__ import annotations

import argparse
import os
import time
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # before NumPy loads
import numpy as np  # noqa: E402
import torch  # noqa: E402

import uavma  # noqa: E402
from uavma.env.rollout import run_episode  # noqa: E402
from uavma.imitation.slot_model import SlotModel, SlotModelHP, _network, load_slot_policy, slot_features  # noqa: E402
from uavma.model.layout import heldout_layouts  # noqa: E402


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--model", type=Path, default=None)
    parser.add_argument("--grid", type=float, default=None, help="the program's grid, m (default: the model's)")
    parser.add_argument("--warden-radius-max", type=float, default=0.0,
                        help="scenario.warden_radius_max, m, of the untrained network's layouts (default 0)")
    args = parser.parse_args()
    torch.set_num_threads(1)
    try:
        os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[0]})
    except (AttributeError, OSError):
        pass
    if args.model is not None:
        config, _, policy = load_slot_policy(args.model, args.grid)
        hp = policy.model.hp
    else:
        config = uavma.Config().with_overrides({"scenario.randomize_layout": True,
                                                "scenario.warden_radius_max": args.warden_radius_max})
        hp = SlotModelHP(grid=args.grid or SlotModelHP().grid)
        probe = heldout_layouts(config)[0]
        torch.manual_seed(0)
        inputs = slot_features(probe.as_array(), np.zeros((1, 2)), 1.0, probe.warden_radius).shape[-1]
        policy = SlotModel(config, _network(inputs, hp.hidden), hp).policy()
    env = uavma.make_env(config.with_overrides({"action.layer": "path"}))
    layer = env.model.solved
    layouts = heldout_layouts(config)
    first, later, mission = [], [], []
    for i, layout in enumerate([layouts[0], *layouts]):  # the first mission again: compiles and warms up
        observations = []
        episode = run_episode(env, lambda obs: (observations.append(obs), policy(obs))[1], options={"layout": layout})
        policy.reset()
        xy, x = episode.trajectory[:-1, :2], episode.antenna_x
        times = []
        for t, obs in enumerate(observations):
            t0 = time.perf_counter()
            policy(obs)
            layer.solve(env.system, xy[t], x[t])
            times.append(1e3 * (time.perf_counter() - t0))
        policy.reset()
        if i:
            first.append(times[0])
            later.append(max(times[1:]))
            mission.append(sum(times))
    disc = config.scenario.warden_radius_max
    what = f"{hp.grid:g} m program" + (f", Warden radius U[0, {disc:g}] m" if disc else "")
    print(f"{what}; {len(first)} held-out layouts, one core: first slot (planning + solve_slot) median "
          f"{np.median(first):.1f} ms, max {np.max(first):.1f} ms; every later slot at most {np.max(later):.1f} ms "
          f"(median of the missions' worst {np.median(later):.1f} ms); the whole mission before take-off "
          f"(planning + every slot's solve_slot) median {np.median(mission):.0f} ms, max {np.max(mission):.0f} ms")


if __name__ == "__main__":
    main()
