"""Ablation of the feasible action layer: what each of its projections is worth (docs/action-layer.md).

Rows (the projections that apply after the paper's projection, SPEC §10):

- ``none``: the paper's layer (``action.layer: paper``);
- ``covert``: the covert projection of w_c only;
- ``covert + interference``: and w_e onto the complement of the covert user's channel;
- ``covert + arrival``: covert and arrival, no interference null (``null_energy_at_user: false``);
- ``all three``: ``action.layer: feasible`` with its defaults.

For each row: the uniform-random policy over ``--random-episodes`` episodes (no learning: what the
layer alone gives), and each of ``--algos`` trained for ``--episodes`` episodes per seed through
the same ``uavma.training.train`` loop as the reproduction, evaluated by its final deterministic
policy.  Every method uses the SPEC §7 defaults; the rows differ only in the layer.

Usage::

    python benchmarks/action_layer.py [--algos sac,moe-sac] [--seeds 0] [--episodes 1000]
        [--random-episodes 100] [--set KEY=VALUE ...] [--jobs 2] [--runs DIR] [--out docs/results/action-layer]

Runs in ``--runs`` are reused when finished and resumed when interrupted.  Writes
``ablation.csv`` (one row per layer variant, method and seed) and ``ablation.md`` (means over
seeds, the Planner's objective for reference when ``--planner DIR`` names a plan folder).
"""

from __future__ import annotations

import argparse
import csv
import io
import json
import statistics
import tempfile
from pathlib import Path
from typing import Any

#: name -> (config overrides, steps of the feasible layer (None: as the config says))
VARIANTS: dict[str, tuple[dict[str, Any], tuple[str, ...] | None]] = {
    "none": ({"action.layer": "paper"}, None),
    "covert": ({"action.layer": "paper"}, ("covert",)),
    "covert + interference": ({"action.layer": "paper"}, ("covert", "interference")),
    "covert + arrival": ({"action.layer": "feasible", "action.null_energy_at_user": False}, None),
    "all three": ({"action.layer": "feasible"}, None),
}
METRICS = ("objective", "reward", "harvested_energy_J", "covert_sum_rate", "propulsion_energy_J", "covert_violations",
           "reached")


def _slug(name: str) -> str:
    return name.replace(" + ", "_").replace(" ", "_")


def _env_id(name: str) -> str:
    return f"uavma-ablation/{_slug(name)}-v0"


def _register(name: str, config: dict[str, Any]) -> None:
    import gymnasium as gym

    _, steps = VARIANTS[name]
    if _env_id(name) not in gym.registry:
        gym.register(id=_env_id(name), entry_point="uavma.env.covert_wpt:CovertWPTEnv",
                     kwargs={"config": config, "layer_steps": steps})


def _make_env(name: str, config: dict[str, Any]) -> Any:
    from uavma.env import CovertWPTEnv

    return CovertWPTEnv(config=config, layer_steps=VARIANTS[name][1])


def _episode_row(episode: Any) -> dict[str, float]:
    return {**{k: float(episode.metrics[k]) for k in METRICS if k != "objective"},
            "objective": float(episode.objective)}


def run_random(name: str, config: dict[str, Any], episodes: int, seed: int) -> dict[str, Any]:
    from uavma.agents.random_agent import RandomPolicy
    from uavma.env.rollout import run_episode

    env = _make_env(name, config)
    policy = RandomPolicy(env.action_space, seed=10_000 + seed)
    rows = [_episode_row(run_episode(env, policy, seed=seed * 100_000 + i)) for i in range(episodes)]
    return {"variant": name, "method": "random", "seed": seed, **{k: statistics.fmean(r[k] for r in rows)
                                                                  for k in METRICS}}


def run_trained(name: str, config: dict[str, Any], algo: str, seed: int, episodes: int, run_dir: Path,
                threads: int) -> dict[str, Any]:
    import torch

    from uavma.env.rollout import run_episode
    from uavma.training import load_agent, train

    torch.set_num_threads(threads)
    result = run_dir / "eval.json"
    if result.exists():
        return json.loads(result.read_text())
    _register(name, config)
    train(algo, run_dir, episodes=episodes, seed=seed, env_id=_env_id(name), resume=True, threads=threads,
          progress=False)
    agent, _ = load_agent(run_dir)
    row = {
        "variant": name,
        "method": algo,
        "seed": seed,
        **_episode_row(run_episode(_make_env(name, config), agent.policy())),
    }
    from uavma._io import atomic_write_json

    atomic_write_json(result, row)
    return row


def _run_trained_args(args: tuple[Any, ...]) -> dict[str, Any]:
    return run_trained(*args)


def _markdown(rows: list[dict[str, Any]], planner_objective: float | None) -> str:
    head = [
        "projections",
        "method",
        "seeds",
        "objective",
        *(["fraction of Planner's"] if planner_objective else []),
        "reward",
        "harvested energy (µJ)",
        "covert sum rate",
        "propulsion (kJ)",
        "covert violations",
        "arrival",
    ]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    keyed: dict[tuple[str, str], list[dict[str, Any]]] = {}
    for r in rows:
        keyed.setdefault((r["variant"], r["method"]), []).append(r)
    for (variant, method), group in keyed.items():
        mean = {k: statistics.fmean(float(r[k]) for r in group) for k in METRICS}
        cells = [variant, method, str(len(group)), f"{mean['objective']:.2f}"]
        if planner_objective:
            cells.append(f"{mean['objective'] / planner_objective:.3f}")
        cells += [
            f"{mean['reward']:.2f}",
            f"{mean['harvested_energy_J'] * 1e6:.3f}",
            f"{mean['covert_sum_rate']:.1f}",
            f"{mean['propulsion_energy_J'] / 1e3:.3f}",
            f"{mean['covert_violations']:.2f}",
            f"{mean['reached']:.2f}",
        ]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--algos", default="sac,moe-sac")
    parser.add_argument("--seeds", default="0")
    parser.add_argument("--episodes", type=int, default=1000)
    parser.add_argument("--random-episodes", type=int, default=100)
    parser.add_argument(
        "--variants", default=",".join(VARIANTS), help="comma-separated subset of: " + ", ".join(VARIANTS)
    )
    parser.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE")
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument(
        "--planner",
        type=Path,
        default=None,
        help="a plan folder (uavma plan --out DIR) whose objective is the reference",
    )
    parser.add_argument("--runs", type=Path, default=Path(tempfile.gettempdir()) / "uavma-action-layer-runs")
    parser.add_argument("--out", type=Path, default=Path("docs/results/action-layer"))
    args = parser.parse_args(argv)

    from uavma._io import atomic_write_text
    from uavma.cli.common import parse_overrides
    from uavma.model.config import Config

    base = Config().with_overrides(parse_overrides(args.overrides))
    variants = [v.strip() for v in args.variants.split(",") if v.strip()]
    for v in variants:
        if v not in VARIANTS:
            parser.error(f"--variants: unknown {v!r}; allowed: {', '.join(VARIANTS)}")
    configs = {v: base.with_overrides(VARIANTS[v][0]).to_dict() for v in variants}
    algos = [a for a in args.algos.split(",") if a]
    seeds = [int(s) for s in args.seeds.split(",") if s]

    rows = [run_random(v, configs[v], args.random_episodes, seed) for v in variants for seed in seeds]
    from uavma._procs import init_worker, process_context

    todo = [
        (v, configs[v], algo, seed, args.episodes, args.runs / f"{_slug(v)}-{algo}-seed{seed}", args.threads)
        for algo in algos
        for v in variants
        for seed in seeds
    ]
    # the toolkit's workers: Ctrl-C ends the script at once (the pool is terminated), checkpoints stay
    with process_context().Pool(args.jobs, initializer=init_worker, initargs=(args.threads,)) as pool:
        for row in pool.imap_unordered(_run_trained_args, todo):
            print(
                f"{row['variant']:<24} {row['method']:<8} seed {row['seed']}: objective {row['objective']:.2f}",
                flush=True,
            )
            rows.append(row)
    order = {v: i for i, v in enumerate(variants)}
    rows.sort(key=lambda r: (order[r["variant"]], r["method"] != "random", r["method"], r["seed"]))
    planner_objective = None
    if args.planner is not None:
        planner_objective = float(json.loads((args.planner / "metrics.json").read_text())["objective"])
    args.out.mkdir(parents=True, exist_ok=True)
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=["variant", "method", "seed", *METRICS])
    writer.writeheader()
    writer.writerows({k: r[k] for k in writer.fieldnames} for r in rows)
    atomic_write_text(args.out / "ablation.csv", buf.getvalue())
    md = _markdown(rows, planner_objective)
    atomic_write_text(args.out / "ablation.md", md)
    print(md)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
