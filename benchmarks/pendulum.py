"""Correctness benchmark: our four agents on Gymnasium ``Pendulum-v1`` with the SPEC §7 defaults.

Each agent (MoE-SAC, SAC, TD3, DDPG; TD3/DDPG with their usual N(0, 0.1^2) exploration noise)
trains for 20,000 steps (100 episodes of 200) per seed through the same ``uavma.training.train``
loop as the paper's runs, with one torch thread.  The *final return* of a run is the mean return of
its deterministic policy over 10 evaluation episodes (fixed evaluation seeds, the same for every
run).  The reference no one here wrote: rl-baselines3-zoo's SAC on Pendulum-v1 (20,000 steps),
-176.33 +/- 101.55 (huggingface.co/sb3/sac-Pendulum-v1); the zoo's SAC uses lr 1e-3, ours the
SPEC's 3e-4.

Usage::

    python benchmarks/pendulum.py [--algos moe-sac,sac,td3,ddpg] [--seeds 0,1,2] [--steps 20000]
                                  [--runs DIR] [--out docs/benchmarks] [--threads 1]

Finished runs in ``--runs`` are reused and interrupted ones resumed, so the script can be stopped
and restarted.  Writes ``pendulum.csv`` (one row per run) and ``pendulum.md`` (mean +/- std over
seeds) into ``--out``.
"""

from __future__ import annotations

import argparse
import csv
import io
import statistics
import sys
import tempfile
from pathlib import Path

import numpy as np

REFERENCE = ("rl-baselines3-zoo SAC, Pendulum-v1, 20k steps (huggingface.co/sb3/sac-Pendulum-v1)", -176.33, 101.55)
EVAL_EPISODES = 10
EVAL_SEEDS = [10_000 + i for i in range(EVAL_EPISODES)]


def evaluate(run_dir: Path) -> tuple[float, float]:
    """Mean and std (over episodes) of the return of the run's deterministic policy on the fixed
    evaluation episodes."""
    from uavma.training import load_agent, make_training_env

    agent, meta = load_agent(run_dir)
    policy = agent.policy()
    env = make_training_env(meta["env_id"])
    returns = []
    for seed in EVAL_SEEDS:
        obs, _ = env.reset(seed=seed)
        total, done = 0.0, False
        while not done:
            obs, reward, terminated, truncated, _ = env.step(policy(obs))
            total += float(reward)
            done = terminated or truncated
        returns.append(total)
    env.close()
    return float(np.mean(returns)), float(np.std(returns))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--algos", default="moe-sac,sac,td3,ddpg")
    parser.add_argument("--seeds", default="0,1,2")
    parser.add_argument("--steps", type=int, default=20_000)
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--runs", type=Path, default=Path(tempfile.gettempdir()) / "uavma-pendulum-runs")
    parser.add_argument("--out", type=Path, default=Path("docs/benchmarks"))
    args = parser.parse_args(argv)

    import torch

    import uavma
    from uavma.training import RunDir, train

    algos = [a for a in args.algos.split(",") if a]
    seeds = [int(s) for s in args.seeds.split(",") if s]
    episodes = args.steps // 200
    rows = []
    for algo in algos:
        for seed in seeds:
            run_dir = args.runs / f"{algo}-seed{seed}"
            train(algo, run_dir, env_id="Pendulum-v1", episodes=episodes, seed=seed, resume=True, threads=args.threads,
                  progress=True)
            meta = RunDir(run_dir).read_meta()
            with open(RunDir(run_dir).progress, encoding="utf-8") as fh:
                progress = list(csv.DictReader(fh))
            torch.set_num_threads(args.threads)
            final, final_std = evaluate(run_dir)
            last10 = float(np.mean([float(r["reward"]) for r in progress[-10:]]))
            rows.append({"algo": algo, "seed": seed, "steps": meta["steps"], "final_return": final,
                         "final_return_std_over_episodes": final_std, "train_return_last10": last10,
                         "wall_s": meta["wall_s"], "threads": meta["threads"]})
            print(f"{algo} seed {seed}: final return {final:.1f} (last 10 training episodes {last10:.1f}), "
                  f"{meta['wall_s']:.0f} s", flush=True)

    args.out.mkdir(parents=True, exist_ok=True)
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=list(rows[0]), lineterminator="\n")
    writer.writeheader()
    writer.writerows(rows)
    (args.out / "pendulum.csv").write_text(buf.getvalue(), encoding="utf-8")

    lines = ["# Pendulum-v1 correctness benchmark", "",
             f"{args.steps} steps per run, SPEC §7 defaults (lr 3e-4, batch 256, 1000 warm-up steps, critics 2x256), "
             f"{args.threads} torch thread(s), uavma {uavma.__version__}, torch {torch.__version__}. Final return = "
             "mean return of the "
             f"deterministic policy over {EVAL_EPISODES} evaluation episodes (seeds "
             f"{EVAL_SEEDS[0]}..{EVAL_SEEDS[-1]}); " "mean ± std over seeds (sample std).", "",
             "| agent | seeds | final return (mean ± std over seeds) | std over evaluation episodes (mean over seeds) "
             "| last 10 training episodes | wall time per run (s) |", "|---|---|---|---|---|---|",]
    for algo in algos:
        mine = [r for r in rows if r["algo"] == algo]
        f = [r["final_return"] for r in mine]
        t = [r["train_return_last10"] for r in mine]
        w = [r["wall_s"] for r in mine]
        e = [r["final_return_std_over_episodes"] for r in mine]

        def sd(x: list[float]) -> float:
            return statistics.stdev(x) if len(x) > 1 else 0.0

        lines.append(f"| {algo} | {len(mine)} | {statistics.mean(f):.1f} ± {sd(f):.1f} | {statistics.mean(e):.1f} | "
                     f"{statistics.mean(t):.1f} ± {sd(t):.1f} | {statistics.mean(w):.0f} |")
    lines += [
        "",
        f"Reference: {REFERENCE[0]}: {REFERENCE[1]} ± {REFERENCE[2]} (mean ± std over evaluation episodes of one "
        "model, "
        "i.e. comparable with the first and second columns).",
        "Wall time: one thread on a 2-core machine shared with other jobs, so it varies by about 2x between runs.",
        "",
    ]
    (args.out / "pendulum.md").write_text("\n".join(lines), encoding="utf-8")
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main())
