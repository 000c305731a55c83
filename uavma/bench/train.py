"""Training throughput (``uavma bench train``): training steps/s of our agents vs Stable-Baselines3's SAC, side by side.

What is measured: environment steps per second of *training* on ``uavma/CovertWPT-v0`` (preset,
``full`` variant) after the warm-up, i.e. per step one action of the policy, one environment step,
one buffer insert and one gradient step on a batch of 256 (critics 2x256, SPEC §7 defaults).  Our
agents are timed through the real training loop (:func:`uavma.training.train`, its CSV's
``wall_s`` and ``steps``); SB3's SAC (``net_arch=[256, 256]``, ``batch_size=256``,
``learning_starts=1000``, ``train_freq=1``, ``gradient_steps=1``, automatic entropy) through
``model.learn`` with a callback that starts the clock when the warm-up ends.  Each thread count
is measured in the same process, one after the other, with ``--repeats`` alternating rounds (the
median is reported), because other jobs may share the machine.

``--together K`` (default 3) adds the issue's form of the target: K seeds of each agent training
at the same time, one process with one torch thread each, on every core (as ``uavma reproduce``
trains the seeds of a method), SB3's SAC the same way; per-run steps/s and their ratio.

The fraction of the machine's limit: the FLOPs of one update (forward and backward of every
network involved, counted by ``torch.utils.flop_counter`` on the agent's real ``update``; matmuls
only, which are all but a few percent of the arithmetic) times the updates per second, divided by
the float32 matmul throughput measured here with the same threads.  Next to it, the share of that
peak which the issue's target ratio to SB3 (:data:`TARGET_RATIO`) would need with the same FLOPs
per update: near or above 100 % no implementation of the same update can reach it on this machine.
For the seeds training at once the peak is the one-thread peak times the cores they keep busy.

Stable-Baselines3 is the optional ``[bench]`` extra; without it only our agents are measured.
"""

from __future__ import annotations

import csv
import os
import statistics
import sys
import tempfile
import time
from typing import Any

import numpy as np

from uavma.bench import affinity, machine_line, pin_to_cores, restored_affinity_and_threads, set_affinity

__all__ = ["bench_train", "report", "update_flops", "matmul_gflops", "TARGET_RATIO"]

#: the throughput targets (issue 10): steps/s of ours over SB3's SAC, same sizes, same machine
TARGET_RATIO = {"sac": 2.0, "moe-sac": 1.5}


def matmul_gflops(threads: int, size: int = 1024, seconds: float = 1.0) -> float:
    """Measured float32 ``size^3`` matmul throughput (GFLOP/s) with ``threads`` torch threads."""
    import torch

    torch.set_num_threads(threads)
    a, b = torch.randn(size, size), torch.randn(size, size)
    for _ in range(3):
        a @ b
    n, t0 = 0, time.perf_counter()
    while time.perf_counter() - t0 < seconds:
        a @ b
        n += 1
    return 2 * size**3 * n / (time.perf_counter() - t0) / 1e9


def update_flops(algo: str, obs_dim: int, act_dim: int, hp: dict[str, Any] | None = None) -> int:
    """FLOPs of one ``agent.update`` on a batch (forward + backward of every network; matmuls),
    counted by ``torch.utils.flop_counter.FlopCounterMode``.  TD3's is the mean over its
    ``policy_delay`` cycle."""
    from torch.utils.flop_counter import FlopCounterMode

    from uavma.agents import ReplayBuffer, make_agent

    agent = make_agent(algo, obs_dim, act_dim, hp, seed=0)
    buffer = ReplayBuffer(obs_dim, act_dim, 1024, seed=0)
    rng = np.random.default_rng(0)
    for _ in range(1024):
        buffer.add(rng.uniform(-1, 1, obs_dim), rng.uniform(-1, 1, act_dim), 0.0, rng.uniform(-1, 1, obs_dim), False)
    cycle = getattr(agent.hp, "policy_delay", 1)
    counter = FlopCounterMode(display=False)
    with counter:
        for _ in range(cycle):
            agent.update(buffer.sample(agent.hp.batch_size))
    return int(counter.get_total_flops() // cycle)


def _ours(algo: str, threads: int, episodes: int, seed: int = 0) -> float:
    from uavma.agents import hp_class
    from uavma.model.config import Config
    from uavma.training import train

    # the clock starts after the episodes that hold the uniform-random warm-up steps
    warmup_episodes = -(-hp_class(algo)().learning_starts // Config().scenario.slots)
    with tempfile.TemporaryDirectory(prefix="uavma-bench-") as tmp:
        train(algo, tmp, episodes=warmup_episodes + episodes, seed=seed, threads=threads, progress=False,
              checkpoint_every=10**9)
        with open(f"{tmp}/progress.csv", encoding="utf-8") as fh:
            rows = list(csv.DictReader(fh))
    first, last = rows[warmup_episodes - 1], rows[-1]
    return (int(last["steps"]) - int(first["steps"])) / (float(last["wall_s"]) - float(first["wall_s"]))


def _sb3(threads: int, episodes: int, seed: int = 0) -> float:
    import torch
    from stable_baselines3 import SAC
    from stable_baselines3.common.callbacks import BaseCallback
    from stable_baselines3.common.logger import Logger

    import uavma

    torch.set_num_threads(threads)
    learning_starts = 1000

    class Clock(BaseCallback):
        t0 = 0.0

        def _on_step(self) -> bool:
            if self.num_timesteps == learning_starts:
                self.t0 = time.perf_counter()
            return True

    env = uavma.make_env()
    model = SAC("MlpPolicy", env, learning_rate=3e-4, buffer_size=1_000_000, learning_starts=learning_starts,
                batch_size=256, tau=0.005, gamma=0.99, train_freq=1, gradient_steps=1,
                policy_kwargs={"net_arch": [256, 256]}, seed=seed, device="cpu", verbose=0)
    model.set_logger(Logger(folder=None, output_formats=[]))  # else SB3 leaves an empty SB3-<date> dir in /tmp
    clock = Clock()
    steps = 40 * episodes
    model.learn(learning_starts + steps, callback=clock, progress_bar=False)
    return steps / (time.perf_counter() - clock.t0)


def bench_train(algos: tuple[str, ...] = ("sac", "moe-sac"), threads: tuple[int, ...] = (1, 2), episodes: int = 20,
                repeats: int = 1, sb3: bool = True, progress: bool = True, together: int = 3) -> dict[str, Any]:
    """Median training steps/s per agent and thread count (see the module docstring); with
    ``together`` >= 1 also the per-run steps/s of that many seeds training at once on the whole
    machine (:func:`_measure_together`)."""
    import torch

    import uavma
    from uavma.env import observation_dim
    from uavma.layers.projection import ActionProjection

    if sb3:
        try:
            import stable_baselines3  # noqa: F401
        except ImportError:
            print("stable-baselines3 is not installed (pip install -c constraints.txt '.[bench]'); measuring our "
                  "agents only", file=sys.stderr)
            sb3 = False
    config = uavma.Config()
    obs_dim, act_dim = observation_dim(config), ActionProjection.from_config(config, "full").dim
    flops = {a: update_flops(a, obs_dim, act_dim) for a in algos}
    results: dict[str, Any] = {"machine": machine_line(), "torch": torch.__version__, "obs_dim": obs_dim,
                               "act_dim": act_dim, "episodes": episodes, "repeats": repeats, "flops_per_update": flops,
                               "by_threads": {}}
    if sb3:
        import stable_baselines3

        results["sb3"] = stable_baselines3.__version__
    from tqdm.auto import tqdm

    names = (*algos, *(["sb3-sac"] if sb3 else []))
    bar = tqdm(total=(len(threads) * repeats + (repeats if together else 0)) * len(names), desc="bench train",
               unit="run", disable=not progress)
    try:
        for t in threads:
            with restored_affinity_and_threads():  # every thread count starts from the whole machine
                results["by_threads"][str(t)] = _measure(t, names, algos, flops, episodes, repeats, bar)
        if together:
            results["together"] = _measure_together(together, names, algos, episodes, repeats, bar)
            _add_together_shares(results["together"], results["by_threads"].get("1"), flops)
    finally:
        bar.close()
    return results


def _one_run(name: str, threads: int, episodes: int, seed: int = 0) -> float:
    """Steps/s of one training run of ``name`` (an agent of ours or ``sb3-sac``)."""
    return _sb3(threads, episodes, seed) if name == "sb3-sac" else _ours(name, threads, episodes, seed)


def _measure_together(runs: int, names: tuple[str, ...], algos: tuple[str, ...], episodes: int, repeats: int,
                      bar: Any) -> dict[str, Any]:
    """``runs`` seeds of each agent training at once, one process with one torch thread each, on
    every core of this process -- how ``uavma reproduce`` trains the seeds of a method.  Per-run
    steps/s is the median over the runs (each timed after its own warm-up), ``total`` their sum;
    the ratio compares per-run steps/s with SB3's SAC trained the same way."""
    from uavma._procs import process_context

    cores = sorted(affinity() or [])
    per_run: dict[str, list[float]] = {name: [] for name in names}
    total: dict[str, list[float]] = {name: [] for name in names}
    ctx = process_context()
    for _ in range(repeats):
        for name in names:
            bar.set_postfix_str(f"{name}, {runs} runs at once")
            with ctx.Pool(runs, initializer=_init_together_worker, initargs=(affinity(),)) as pool:
                rates = pool.starmap(_one_run, [(name, 1, episodes, seed) for seed in range(runs)])
            per_run[name].append(statistics.median(rates))
            total[name].append(sum(rates))
            bar.update(1)
    entry: dict[str, Any] = {"runs": runs, "cores": cores, "threads_per_run": 1,
                             "per_run_steps_per_s": {k: statistics.median(v) for k, v in per_run.items()},
                             "total_steps_per_s": {k: statistics.median(v) for k, v in total.items()},
                             "samples": per_run}
    if "sb3-sac" in names:
        entry["ratio_to_sb3"] = {a: entry["per_run_steps_per_s"][a] / entry["per_run_steps_per_s"]["sb3-sac"]
                                 for a in algos}
    return entry


def _init_together_worker(cores: set[int] | None) -> None:
    from uavma._procs import init_worker

    init_worker(1)
    set_affinity(cores)  # the forkserver may have been started while a benchmark pinned this process to fewer cores


def _measure(threads: int, names: tuple[str, ...], algos: tuple[str, ...], flops: dict[str, int], episodes: int,
             repeats: int, bar: Any) -> dict[str, Any]:
    """One thread count of :func:`bench_train`, pinned to as many cores: median steps/s per agent,
    their ratio to SB3's SAC and their fraction of the measured matmul peak."""
    cores = pin_to_cores(threads)
    samples: dict[str, list[float]] = {name: [] for name in names}
    load = [os.getloadavg()[0]]
    for _ in range(repeats):
        for name in samples:
            bar.set_postfix_str(f"{name}, {threads} thread(s)")
            samples[name].append(_one_run(name, threads, episodes))
            load.append(os.getloadavg()[0])
            bar.update(1)
    peak = matmul_gflops(threads)
    entry: dict[str, Any] = {"cores": cores, "matmul_gflops": peak, "load_average_1min": load,
                             "steps_per_s": {k: statistics.median(v) for k, v in samples.items()}, "samples": samples}
    sps = entry["steps_per_s"]
    if "sb3-sac" in names:
        entry["ratio_to_sb3"] = {a: sps[a] / sps["sb3-sac"] for a in algos}
        entry["target_fraction_of_matmul_peak"] = _target_fractions(flops, sps["sb3-sac"], peak, algos)
    entry["fraction_of_matmul_peak"] = {a: _peak_share(flops[a], sps[a], peak) for a in algos}
    return entry


def _add_together_shares(entry: dict[str, Any], one_thread: dict[str, Any] | None, flops: dict[str, int]) -> None:
    """Shares of the machine's matmul peak for runs training at once: the runs keep at most one
    core each busy, so the peak is that many times the measured one-thread peak (none without a
    one-thread measurement)."""
    busy = entry["cores_busy"] = min(entry["runs"], len(entry["cores"]))
    if not one_thread or not busy:
        return
    peak = entry["matmul_gflops"] = one_thread["matmul_gflops"] * busy
    entry["fraction_of_matmul_peak"] = {a: _peak_share(flops[a], entry["total_steps_per_s"][a], peak) for a in flops}
    if "sb3-sac" in entry["total_steps_per_s"]:
        entry["target_fraction_of_matmul_peak"] = _target_fractions(flops, entry["total_steps_per_s"]["sb3-sac"], peak,
                                                                    tuple(flops))


def _target_fractions(flops: dict[str, int], sb3_steps_per_s: float, peak_gflops: float,
                      algos: tuple[str, ...]) -> dict[str, float]:
    """Share of the matmul peak that :data:`TARGET_RATIO` x SB3's steps/s would take with ``flops`` per update."""
    return {a: _peak_share(flops[a], TARGET_RATIO[a] * sb3_steps_per_s, peak_gflops) for a in algos
            if a in TARGET_RATIO}


def _peak_share(flops_per_update: int, steps_per_s: float, peak_gflops: float) -> float:
    """The share of a ``peak_gflops`` matmul peak that ``steps_per_s`` updates of ``flops_per_update`` take."""
    return flops_per_update * steps_per_s / (peak_gflops * 1e9)


def report(result: dict[str, Any]) -> str:
    lines = [f"machine: {result['machine']}; torch {result['torch']}"
             + (f"; stable-baselines3 {result['sb3']}" if "sb3" in result else ""),
             f"uavma/CovertWPT-v0 (obs {result['obs_dim']}, act {result['act_dim']}), batch 256, critics 2x256, one "
             "gradient step per env step; "
             f"{result['episodes']} training episodes after the 1000-step warm-up, median of {result['repeats']}"]
    for a, f in result["flops_per_update"].items():
        lines.append(f"FLOPs per update ({a}): {f / 1e6:.1f} MFLOP")
    for t, entry in result["by_threads"].items():
        lines.append(f"-- {t} thread(s), cores {entry['cores']}; measured fp32 matmul peak "
                     f"{entry['matmul_gflops']:.1f} GFLOP/s; "
                     f"1-min load average {min(entry['load_average_1min']):.1f}..{max(entry['load_average_1min']):.1f} "
                     "(ours included)")
        for name, sps in entry["steps_per_s"].items():
            extra = ""
            if name in entry.get("ratio_to_sb3", {}):
                extra += f"  x{entry['ratio_to_sb3'][name]:.2f} SB3"
            if name in entry["fraction_of_matmul_peak"]:
                extra += f"  {100 * entry['fraction_of_matmul_peak'][name]:.0f}% of matmul peak"
            lines.append(f"  {name:<8} {sps:7.1f} steps/s{extra}")
        lines += _target_lines(entry.get("target_fraction_of_matmul_peak", {}))
    if "together" in result:
        entry = result["together"]
        peak = entry.get("matmul_gflops")
        lines.append(f"-- {entry['runs']} seeds of each agent training at once, one process x "
                     f"{entry['threads_per_run']} thread each, cores {entry['cores']}"
                     + (f"; {entry['cores_busy']} x the 1-thread peak = {peak:.1f} GFLOP/s" if peak else ""))
        for name, sps in entry["per_run_steps_per_s"].items():
            extra = f"  x{entry['ratio_to_sb3'][name]:.2f} SB3" if name in entry.get("ratio_to_sb3", {}) else ""
            if name in entry.get("fraction_of_matmul_peak", {}):
                extra += f"  {100 * entry['fraction_of_matmul_peak'][name]:.0f}% of that peak"
            lines.append(f"  {name:<8} {sps:7.1f} steps/s per run ({entry['total_steps_per_s'][name]:.1f} in "
                         f"all){extra}")
        lines += _target_lines(entry.get("target_fraction_of_matmul_peak", {}))
    return "\n".join(lines)


def _target_lines(fractions: dict[str, float]) -> list[str]:
    return [f"  target {a} x{TARGET_RATIO[a]:g} SB3 would need {100 * f:.0f}% of the matmul peak with these FLOPs"
            for a, f in fractions.items()]
