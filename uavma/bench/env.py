"""``uavma bench env``: environment steps/s and batched slot evaluations/s, on one core.

Usage: ``uavma bench env [--steps N] [--batch B] [--num-envs K]``.  Prints steps/s of the raw
environment (under ``action.layer: paper``, ``solved`` and ``path``) and of ``gymnasium.make`` (with its
default wrappers), the time split of one step, env-steps/s of the vector environment
(``make_vec(..., vectorization_mode="vector_entry_point")``, K missions per call) under every
action layer beside Stable-Baselines3's ``DummyVecEnv`` over the single environment (the
``[bench]`` extra), :func:`uavma.solve_beams`'s time per slot alone and in batches of K, and slot
evaluations/s of the vectorized physics (:func:`uavma.model.physics.slot_metrics`) on B slots at once.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from uavma.bench import machine_line, pin_to_cores, restored_affinity_and_threads

__all__ = ["bench_env"]


def _rate(fn: Any, count: int, repeats: int = 3) -> float:
    best = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return count / best


def _vector_rates(num_envs: int, calls: int, seed: int) -> dict[str, float]:
    """env-steps/s of K missions per call: our vector environment (both layers), SB3's DummyVecEnv."""
    import gymnasium as gym

    import uavma
    from uavma.model.config import ACTION_LAYERS

    out: dict[str, float] = {}
    envs = {layer: gym.make_vec(uavma.ENV_ID, num_envs=num_envs, vectorization_mode="vector_entry_point",
                                config={"action": {"layer": layer}}) for layer in ACTION_LAYERS}
    for layer, env in envs.items():
        actions = np.random.default_rng(seed).uniform(-1, 1, size=(calls, *env.action_space.shape)).astype(np.float32)
        env.reset(seed=seed)
        out[f"vector_{layer}"] = _rate(lambda env=env, actions=actions: [env.step(a) for a in actions],
                                       calls * num_envs)
    actions = np.random.default_rng(seed).uniform(-1, 1, size=(calls,
                                                               *envs["paper"].action_space.shape)).astype(np.float32)
    try:
        from stable_baselines3.common.vec_env import DummyVecEnv
    except ImportError:
        return out
    dummy = DummyVecEnv([uavma.make_env for _ in range(num_envs)])
    dummy.reset()
    few = actions[: max(1, calls // 4)]
    out["sb3_dummy_vec_env_paper"] = _rate(lambda: [dummy.step(a) for a in few], len(few) * num_envs)
    return out


def _beam_times(num_envs: int, seed: int) -> dict[str, float]:
    """Microseconds per slot of :class:`uavma.solvers.beams.BeamSolver` on the preset: one slot per
    call, and ``num_envs`` slots per call (random UAV positions and antenna positions)."""
    from uavma.model.config import Config
    from uavma.model.system import SystemModel
    from uavma.solvers.beams import BeamSolver

    config = Config()
    system = SystemModel.from_config(config)
    solver = BeamSolver.from_system(system, config.reward)
    rng = np.random.default_rng(seed)
    r = config.radio
    free = r.array_length - (r.antennas - 1) * r.wavelength / 2
    uav_xy = rng.uniform(0.0, 300.0, (num_envs, 2))
    spacing = r.wavelength / 2 + rng.dirichlet(np.ones(r.antennas), num_envs)[:, :-1] * free * rng.uniform(
        0, 1, (num_envs, 1)
    )
    antenna_x = np.concatenate([np.zeros((num_envs, 1)), np.cumsum(spacing, axis=1)], axis=1)
    alone = _rate(lambda: [solver(system, uav_xy[i], antenna_x[i]) for i in range(num_envs)], num_envs)
    batched = _rate(lambda: [solver(system, uav_xy, antenna_x) for _ in range(5)], 5 * num_envs)
    return {"solve_beams_us_per_slot_alone": 1e6 / alone, "solve_beams_us_per_slot_batched": 1e6 / batched}


def _batched_rates(env: Any, batch: int, rng: np.random.Generator) -> dict[str, Any]:
    """Slot evaluations/s of the batched physics over ``batch`` random slots (NumPy in one call and
    in chunks, torch in chunks) and actions/s of the batched projection."""
    from uavma.model._array import NUMPY as np_ns
    from uavma.model.physics import slot_metrics

    proj = env.projection
    b_actions = rng.uniform(-1, 1, size=(batch, env.action_space.shape[0]))
    b = proj(b_actions, xp=np_ns)
    lo, hi = np.array([0.0, 0.0]), np.array(env.config.scenario.area[1::2])
    xy = rng.uniform(lo, hi, size=(batch, 2))
    arrays = [np.ascontiguousarray(a) for a in (xy, b.antenna_x, b.w_c, b.w_e, b.velocity)]
    batched = _rate(lambda: slot_metrics(env.system, *arrays, xp=np_ns), batch)
    chunk = 4096  # keeps the (chunk, E, N) temporaries in the L2 cache

    def chunked(arrs: list[Any], xp: Any) -> None:
        for i in range(0, batch, chunk):
            slot_metrics(env.system, *(a[i : i + chunk] for a in arrs), xp=xp)

    batched_chunked = _rate(lambda: chunked(arrays, np_ns), batch)
    import torch
    from array_api_compat import array_namespace

    tensors = [torch.from_numpy(a) for a in arrays]
    batched_torch = _rate(lambda: chunked(tensors, array_namespace(tensors[0])), batch)
    batched_proj = _rate(lambda: proj(b_actions, xp=np_ns), batch)
    return {
        "slot_evals_per_s": batched,
        "slot_evals_per_s_numpy_chunked": batched_chunked,
        "slot_evals_per_s_torch_chunked": batched_torch,
        "chunk": chunk,
        "projections_per_s": batched_proj,
    }


def bench_env(steps: int = 20000, batch: int = 100_000, seed: int = 0, num_envs: int = 256) -> dict[str, Any]:
    """Every number of the module docstring, pinned to one core and one torch thread (both restored afterwards)."""
    with restored_affinity_and_threads():
        return _bench_env(steps, batch, seed, num_envs)


def _step_split(env: Any, actions: np.ndarray) -> dict[str, float]:
    """Where a step's time goes (us): the same calls ``step()`` makes, timed one by one."""
    from uavma.model._array import NUMPY as np_ns
    from uavma.model.physics import channels, slot_metrics

    y = np.clip(actions[:2000].astype(np.float64), -1, 1)
    proj = env.projection
    acts = [proj(a, xp=np_ns) for a in y]
    q = np.asarray(env.config.scenario.start, dtype=np.float64) + 50.0
    parts = {
        "projection": _rate(lambda: [proj(a, xp=np_ns) for a in y], len(y)),
        "slot physics": _rate(
            lambda: [slot_metrics(env.system, q, a.antenna_x, a.w_c, a.w_e, a.velocity, xp=np_ns) for a in acts], len(y)
        ),
        "observation": _rate(lambda: [env._observation() for _ in y], len(y)),
        "channels only": _rate(lambda: [channels(env.system, q, a.antenna_x, xp=np_ns) for a in acts], len(y)),
    }
    return {k: 1e6 / v for k, v in parts.items()}


def _bench_env(steps: int, batch: int, seed: int, num_envs: int) -> dict[str, Any]:
    import gymnasium as gym

    import uavma

    cores = pin_to_cores(1)
    try:
        import torch

        torch.set_num_threads(1)
    except ImportError:  # pragma: no cover
        pass
    env = uavma.make_env()
    rng = np.random.default_rng(seed)
    actions = rng.uniform(-1, 1, size=(steps, env.action_space.shape[0])).astype(np.float32)

    def run(e: Any) -> None:
        e.reset(seed=seed)
        for a in actions:
            if e.step(a)[2]:
                e.reset()

    raw = _rate(lambda: run(env), steps)
    wrapped_env = gym.make(uavma.ENV_ID)
    wrapped = _rate(lambda: run(wrapped_env), steps)
    def layer_rate(layer: str, count: int) -> float:
        layered = uavma.make_env({"action": {"layer": layer}})
        layer_actions = rng.uniform(-1, 1, size=(count, layered.action_space.shape[0])).astype(np.float32)

        def run_layer() -> None:
            layered.reset(seed=seed)
            for a in layer_actions:
                if layered.step(a)[2]:
                    layered.reset()

        return _rate(run_layer, len(layer_actions))

    raw_solved = layer_rate("solved", max(200, steps // 10))
    raw_path = layer_rate("path", max(80, steps // 100))  # a solve_slot per step: about 10 ms

    split = _step_split(env, actions)
    batched = _batched_rates(env, batch, rng)
    vector = _vector_rates(num_envs, max(10, steps // num_envs), seed)  # about `steps` env-steps per layer
    beams = _beam_times(num_envs, seed)
    return {"num_envs": num_envs, "vector_env_steps_per_s": vector, "machine": machine_line(), "cores": cores,
            "threads": 1, "env_steps_per_s": raw, "env_steps_per_s_solved": raw_solved,
            "env_steps_per_s_path": raw_path,
            "env_steps_per_s_gym_make": wrapped, **beams, "step_us": 1e6 / raw, "split_us": split, "batch": batch,
            **batched}


def report(result: dict[str, Any]) -> str:
    lines = [
        f"machine: {result['machine']}; pinned to core(s) {result['cores']}; {result['threads']} thread",
        f"single environment (raw CovertWPTEnv): {result['env_steps_per_s']:,.0f} steps/s "
        f"({result['step_us']:.1f} us/step); "
        f"under action.layer: solved {result['env_steps_per_s_solved']:,.0f} steps/s, "
        f"path {result.get('env_steps_per_s_path', float('nan')):,.0f} steps/s",
        f"solve_beams: {result['solve_beams_us_per_slot_alone']:,.0f} us per slot one slot per call, "
        f"{result['solve_beams_us_per_slot_batched']:,.1f} us per slot in batches of {result['num_envs']}",
        f"through gymnasium.make (default wrappers): {result['env_steps_per_s_gym_make']:,.0f} steps/s",
        "time of the parts of one step (us):",
    ]
    lines += [f"  {k:<14} {v:6.1f}" for k, v in result["split_us"].items()]
    lines += [
        f"batched physics (float64), {result['batch']:,} slots: NumPy in one call "
        f"{result['slot_evals_per_s']:,.0f} slot evaluations/s; "
        f"NumPy in chunks of {result['chunk']} {result['slot_evals_per_s_numpy_chunked']:,.0f}/s; "
        f"torch (1 thread) in chunks of {result['chunk']} {result['slot_evals_per_s_torch_chunked']:,.0f}/s",
        f"batched projection: {result['projections_per_s']:,.0f} actions/s",
        f"vector environment, K = {result['num_envs']} missions per call (env-steps/s): "
        + ", ".join(f"{k.replace('_', ' ')} {v:,.0f}" for k, v in result["vector_env_steps_per_s"].items()),
    ]
    return "\n".join(lines)
