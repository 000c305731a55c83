"""``uavma generalize``: one policy for any mission, measured on layouts it has never seen.

Trains, under the solved action layer (``action.layer: solved``, SPEC §11; the config's own layer
when it sets ``feasible``), MoE-SAC, SAC and FT on randomized layouts
(``scenario.randomize_layout: true``) and MoE-SAC on the config's own layout only ("preset"), then
evaluates every final deterministic policy on the held-out layouts (:func:`uavma.model.layout.heldout_layouts`)
against the Planner run on each of them, and the Random baseline.

Layout of the output folder::

    DIR/generalize.json                  budget, config, timings
    DIR/runs/<policy>/seed<k>/           training runs (uavma.training)
    DIR/planner/layout<ii>/              the Planner's plan of held-out layout ii
    DIR/evaluations/<policy>/seed<k>/layout<ii>/   each policy's episode on layout ii (metrics, plan, trajectory)
    DIR/layouts.csv                      one row per layout, policy and seed
    DIR/summary.csv, summary.md, report.md
    DIR/figures/{objective_vs_planner,trajectories}.{png,pdf}

Like ``uavma reproduce``: finished work is reused, interrupted runs resume, every file is written
atomically, one progress bar covers the trainings and plans.
"""

from __future__ import annotations

import json
import math
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from uavma._io import folder_lock
from uavma.errors import ConfigError
from uavma.experiments.jobs import Job
from uavma.model.config import Config
from uavma.model.layout import heldout_layouts, heldout_name, with_layout
from uavma.reporting.budget import Budget
from uavma.reporting.folders import GeneralizationFolder
from uavma.reporting.generalize_report import write_outputs
from uavma.reporting.methods import method_by_name
from uavma.reporting.tables import write_csv

__all__ = ["QUICK", "FULL", "POLICIES", "generalize", "Policy"]


QUICK = Budget("quick", seeds=1, episodes=150, layouts=20, planner_restarts=1, planner_iterations=500,
               imitation_layouts=40, slot_model_steps=4000)
FULL = Budget("full", seeds=1, episodes=1000, layouts=20, planner_restarts=4, imitation_layouts=1000,
              slot_model_steps=100_000, program_grid=2.5)


#: The row of the slot model's program (uavma.imitation.slot_model).
MODEL_POLICY = "Learned g + DP"


@dataclass(frozen=True)
class Policy:
    name: str  # as in the tables
    method: str  # the method of uavma.reporting.methods that trains it (a plan: the Planner of its variant)
    randomized: bool  # trained on random layouts (else on the config's own layout)
    kind: str = "trained"  # "trained" (uavma.training), "imitation" or "model" (uavma.imitation), "plan" (per layout)
    layers: tuple[str, ...] = ("feasible", "solved", "path")  # the benchmark's layers it is a row of
    color: str = ""  # the figures' colour when it has no method of its own (imitation)

    @property
    def learned(self) -> bool:
        """A policy learned for the whole task (not the straight line, FT's fixed path or Random)."""
        return self.kind != "plan" and self.method not in ("FT", "Random")

    @property
    def style(self) -> tuple[str, str, str]:
        """Colour, marker and line style in the figures: its method's, the preset-trained one dashed
        with diamonds, the learners from the optimum their own colour with triangles."""
        if self.kind in ("imitation", "model"):
            return self.color, {"BC": ">", "DAgger": "<"}.get(self.name, "p"), "-."
        m = method_by_name(self.method)
        return (m.color, m.marker, "-") if self.randomized else (m.color, "D", "--")


POLICIES: tuple[Policy, ...] = (
    Policy("MoE-SAC", "MoE-SAC", True),
    Policy("SAC", "SAC", True),
    Policy("MoE-SAC (preset)", "MoE-SAC", False),
    Policy("FT", "FT", True, layers=("feasible", "solved")),  # FT has no action under path
    Policy("Straight line", "Planner (FT)", True, kind="plan", layers=("path",)),
    Policy("BC", "", True, kind="imitation", layers=("path",), color="#009E73"),
    Policy("DAgger", "", True, kind="imitation", layers=("path",), color="#CC79A7"),
    Policy(MODEL_POLICY, "", True, kind="model", layers=("path",), color="#882255"),
    Policy("Random", "Random", True),
)


def policies_of(layer: str, disc: bool = False) -> tuple[Policy, ...]:
    """The rows of the benchmark under ``layer``; with ``disc`` (layouts with a Warden radius of
    their own, ``scenario.warden_radius_max > 0``) those that fly one layout at a time (the vector
    environment that trains the others takes one radius: docs/generalization.md)."""
    return tuple(p for p in POLICIES if layer in p.layers
                 and (not disc or p.kind in ("plan", "model") or p.method == "Random"))


def _policies(config: Config) -> tuple[Policy, ...]:
    """The benchmark's rows for ``config``."""
    return policies_of(layer_of(config), config.scenario.layouts_carry_radius)


#: Random episodes per held-out layout (Random has no deterministic policy).
RANDOM_EPISODES = 5


def layer_of(config: Config) -> str:
    """The action layer of the benchmark: ``path`` unless the config asks for ``feasible`` or
    ``solved`` (the paper's layer never arrives on a new layout, so it is not offered here)."""
    return config.action.layer if config.action.layer in ("feasible", "solved") else "path"


def _configs(config: Config) -> tuple[Config, Config]:
    """(randomized, preset) training configs: the benchmark's layer, with and without random layouts."""
    layered = config.with_overrides({"action.layer": layer_of(config)})
    return layered.with_overrides({"scenario.randomize_layout": True}), layered.with_overrides(
        {"scenario.randomize_layout": False}
    )


def _jobs(out: Path, budget: Budget, config: Config) -> list[Job]:
    randomized, preset = _configs(config)
    folder = GeneralizationFolder(out)
    jobs = []
    for policy in _policies(config):
        if policy.method == "Random" or policy.kind != "trained":
            continue
        cfg = randomized if policy.randomized else preset
        for seed in range(budget.seeds):
            jobs.append(
                Job(
                    policy.method,
                    seed,
                    budget.episodes,
                    str(folder.run_dir(policy.name, seed)),
                    cfg.to_dict(),
                    tag="" if policy.randomized else "preset",
                )
            )
    for i, layout in enumerate(heldout_layouts(randomized, budget.layouts)):
        cfg = with_layout(preset, layout)
        jobs.append(
            Job(
                "Planner",
                0,
                0,
                str(folder.mission_dir("Planner", 0, i)),
                cfg.to_dict(),
                budget.planner_restarts,
                budget.planner_iterations,
                tag=f"layout{i:02d}",
                planner_grid=budget.planner_grid,
            )
        )
        for policy in _policies(config):
            if policy.kind == "plan":  # the straight line with solve_slot, FT's own optimum
                jobs.append(Job(policy.method, 0, 0, str(folder.mission_dir(policy.name, 0, i)), cfg.to_dict(),
                                tag=f"layout{i:02d}"))
    return jobs


def _imitation(out: Path, budget: Budget, config: Config, workers: int, progress: bool, backend: str = "local",
               address: str | None = None) -> None:
    """Under ``path``: the experts' dataset of training layouts (``DIR/expert_data``, reused), and on
    it behaviour cloning, DAgger and the slot model, into their run folders (uavma.imitation)."""
    from uavma._procs import torch_threads
    from uavma.imitation import SlotModelHP, expert_data, fit_slot_model, imitate

    randomized, _ = _configs(config)
    folder = GeneralizationFolder(out)
    kinds = {p.kind for p in _policies(config)} & {"imitation", "model"}
    for seed in range(budget.seeds):
        done = {p.kind: (folder.run_dir(p.name, seed) / "policy.pt").exists() for p in POLICIES
                if p.kind in kinds}  # BC's and DAgger's are written together
        if all(done.values()):
            continue
        data = expert_data(randomized, budget.imitation_layouts or 1, out / "expert_data", workers=workers,
                           progress=progress, backend=backend, address=address)
        with torch_threads(workers):
            if not done.get("imitation", True):
                imitate(data, out / "runs", seed=seed, progress=progress)
            hp = SlotModelHP(**({"steps": budget.slot_model_steps} if budget.slot_model_steps else {}))
            fit_slot_model(data, folder.run_dir(MODEL_POLICY, seed), hp, seed=seed, progress=progress)
    rows = []  # what the learners cost and how DAgger's rounds went, for the report (the runs are not exported)
    dataset = json.loads((out / "expert_data" / "dataset.json").read_text())
    for seed in range(budget.seeds if "imitation" in kinds else 0):
        meta = json.loads((folder.run_dir("DAgger", seed) / "run.json").read_text())
        for h in meta["imitation"]["history"]:
            rows.append({"seed": seed, "layouts": dataset["layouts"], "table_s_per_layout": dataset["table_s_mean"],
                         **{k: h[k] for k in ("round", "samples", "flown_objective_mean", "loss", "round_s")}})
    if rows:
        write_csv(out / "imitation.csv", rows)
    fits = []  # the slot model's fit, every checkpoint
    for seed in range(budget.seeds):
        fit = json.loads((folder.run_dir(MODEL_POLICY, seed) / "run.json").read_text())["slot_model"]
        fits += [{"seed": seed, "layouts": fit["layouts"], "validation_layouts": fit["validation_layouts"],
                  "samples": fit["samples"], "g_std": fit["g_std"], **h} for h in fit["history"]]
    write_csv(out / "slot_model.csv", fits)


def _decision_ms(policy: Any, observations: list[np.ndarray], beams: Any = None, per_slot: bool = False,
                 repeats: int = 3) -> float:
    """Wall time (ms) the policy takes to decide a whole mission, best of ``repeats``: one call per
    slot and, under ``action.layer: solved`` or ``path``, the solves of every slot, ``beams(t)`` for
    slot ``t`` after its decision (``per_slot``) or ``beams(None)`` for all slots at once after the last."""
    best = math.inf
    for _ in range(repeats):
        if hasattr(policy, "reset"):  # a policy that plans on a layout's first slot plans in every repeat
            policy.reset()
        t0 = time.perf_counter()
        for t, obs in enumerate(observations):
            policy(obs)
            if beams is not None and per_slot:
                beams(t)
        if beams is not None and not per_slot:
            beams(None)
        best = min(best, time.perf_counter() - t0)
    return 1e3 * best


def _evaluate(out: Path, budget: Budget, config: Config, progress: bool) -> list[dict[str, Any]]:
    """Every policy on every held-out layout (reusing saved evaluations); one row each."""
    from tqdm.auto import tqdm

    from uavma._procs import torch_threads
    from uavma.env import CovertWPTEnv
    from uavma.experiments.evaluation import run_policy

    randomized, _ = _configs(config)
    layouts = heldout_layouts(randomized, budget.layouts)
    folder = GeneralizationFolder(out)
    planner = [json.loads((folder.mission_dir("Planner", 0, i) / "metrics.json").read_text())
               for i in range(len(layouts))]
    policies = _policies(config)
    cases = [(p, s) for p in policies if p.kind != "plan" for s in range(budget.seeds)]
    rows: list[dict[str, Any]] = []
    with torch_threads(1), tqdm(total=len(cases) * len(layouts), desc="evaluate", unit="mission",
                                disable=not progress, dynamic_ncols=True) as bar:  # decision times: one core
        for policy, seed in cases:
            env = act = None  # the policy is loaded only for missions not saved yet (an export keeps no policies)
            for i, layout in enumerate(layouts):
                where = folder.mission_dir(policy.name, seed, i)
                if not (where / "metrics.json").exists():
                    if env is None:
                        random = policy.method == "Random"
                        variant, act = ("full", None) if random else run_policy(folder.run_dir(policy.name, seed),
                                                                                    budget.program_grid)[1:]
                        env = CovertWPTEnv(randomized, variant)
                    _evaluate_mission(env, act, policy, seed, i, layout, where)
                metrics = json.loads((where / "metrics.json").read_text())
                ref = float(planner[i]["objective"])
                rows.append(_row(i, policy.name, seed, metrics, ref, float(metrics.get("decision_ms", math.nan))))
                bar.update(1)
    for policy in policies:
        if policy.kind == "plan":
            for i in range(len(layouts)):
                p = json.loads((folder.mission_dir(policy.name, 0, i) / "metrics.json").read_text())
                rows.append(_row(i, policy.name, 0, p, float(planner[i]["objective"]), 1e3 * float(p["wall_s"])))
    rows += [_row(i, "Planner", 0, p, float(p["objective"]), 1e3 * float(p["wall_s"])) for i, p in enumerate(planner)]
    return rows


def _evaluate_mission(env: Any, act: Any, policy: Policy, seed: int, i: int, layout: Any, where: Path) -> None:
    """One policy's mission on held-out layout ``i`` (Random: the mean of its missions, the first
    saved), with the decision time of the deterministic policy, saved to ``where``."""
    from uavma.env.rollout import run_episode, save_episode
    from uavma.experiments.evaluation import random_episodes

    options, per_slot, slot = {"layout": layout}, math.nan, math.nan
    if act is None:
        episodes, mean = random_episodes(env, 1000 * seed + i, RANDOM_EPISODES, options=options)
        episode, decision = episodes[0], math.nan
    else:
        observations: list[np.ndarray] = []
        episode = run_episode(env, lambda obs: (observations.append(obs), act(obs))[1], options=options)
        solve = None
        if env.model.solved is not None:  # the mission's own solves: beams (solved), antennas and beams (path)
            xy, x, layer = episode.trajectory[:-1, :2], episode.antenna_x, env.model.solved

            def solve(t: int | None, system: Any = env.system) -> Any:
                return layer.solve(system, xy, x) if t is None else layer.solve(system, xy[t], x[t])

            # the observation does not depend on the beams: a mission's decisions can come first and
            # its beams in one batched solve (the same beams bit for bit); online, one solve per slot
            per_slot = _decision_ms(act, observations, solve, per_slot=True)
            slot = per_slot / len(observations)
        decision = _decision_ms(act, observations, solve)
        mean = {**episode.metrics, "objective": episode.objective}
    extra = {"policy": policy.name, "seed": seed, "layout": i, "layout_set": heldout_name(env.config),
             "layout_positions": layout.to_dict(), "decision_ms": decision, "decision_per_slot_ms": per_slot,
             "decision_slot_ms": slot, "planning_ms": float(getattr(act, "last_planning_ms", math.nan)), **mean}
    save_episode(episode, where, extra)


def _then(out: Path, budget: Budget, config: Config, workers: int, progress: bool, backend: str = "local",
          address: str | None = None) -> list[dict[str, Any]]:
    """After the jobs: the learners from the optimum (under ``path``), then every evaluation."""
    if any(p.kind in ("imitation", "model") for p in _policies(config)):
        _imitation(out, budget, config, workers, progress, backend, address)
    return _evaluate(out, budget, config, progress)


def _row(layout: int, policy: str, seed: int, metrics: dict[str, Any], planner_objective: float,
         decision_ms: float) -> dict[str, Any]:
    """One row of layouts.csv from a mission's saved metrics."""
    objective = float(metrics["objective"])
    return {
        "layout": layout,
        "policy": policy,
        "seed": seed,
        "objective": objective,
        "planner_objective": planner_objective,
        "fraction_of_planner": objective / planner_objective if planner_objective > 0 else math.nan,
        "reward": float(metrics["reward"]),
        "harvested_energy_uJ": 1e6 * float(metrics["harvested_energy_J"]),
        "covert_sum_rate": float(metrics["covert_sum_rate"]),
        "propulsion_energy_kJ": 1e-3 * float(metrics["propulsion_energy_J"]),
        "covert_violations": float(metrics["covert_violations"]),
        "reached": float(metrics["reached"]),
        "decision_ms": decision_ms,
        # one slot's decision and solve, online (policy, then solve_slot or the beams, per slot)
        "decision_slot_ms": float(metrics.get("decision_slot_ms", math.nan)),
    }


def generalize(
    out_dir: str | Path,
    mode: str = "quick",
    config: Config | None = None,
    seeds: int | None = None,
    episodes: int | None = None,
    layouts: int | None = None,
    planner_restarts: int | None = None,
    planner_iterations: int | None = None,
    jobs: int | None = None,
    progress: bool = True,
    backend: str = "local",
    address: str | None = None,
    imitation_layouts: int | None = None,
    slot_model_steps: int | None = None,
    program_grid: float | None = None,
    planner_grid: float | None = None,
) -> Path:
    """Train, plan, evaluate on the held-out layouts and write tables, figures and the report;
    ``imitation_layouts``: the training layouts of the learners from the optimum, ``slot_model_steps``
    the slot model's gradient steps, ``program_grid`` (m) the grid of its program at decision time,
    ``planner_grid`` (m) the global Planner's (None: the mode's)."""
    import platform

    from uavma.experiments.jobs import available_cores, run_experiment, threads_per_job

    budget = {"quick": QUICK, "full": FULL}[mode].given(seeds=seeds, episodes=episodes, layouts=layouts,
                                                        planner_restarts=planner_restarts,
                                                        planner_iterations=planner_iterations,
                                                        imitation_layouts=imitation_layouts,
                                                        slot_model_steps=slot_model_steps,
                                                        program_grid=program_grid, planner_grid=planner_grid)
    config = config or Config()
    _configs(config)  # the layer must be valid for this config (e.g. arrival_radius > 0)
    out = Path(out_dir)
    with folder_lock(out):  # one writer per experiment folder: a second command into it is refused
        record: dict[str, Any] = {"budget": budget.__dict__, "config": config.to_dict(),
                                  "layout_set": heldout_name(config)}

        def ready(old: dict[str, Any]) -> None:
            # a budget key added since the folder was made (None: its default) is the same budget
            earlier = {**{k: None for k in record["budget"]}, **(old.get("budget") or {})} if old else {}
            if old and (earlier != record["budget"] or not config.same_as_stored(old.get("config"))):
                raise ConfigError(f"--out: {out} holds a generalization run with another budget or config; "
                                  "use a new --out")

        cores = available_cores()
        n_jobs = jobs or cores
        record["machine"] = f"{platform.processor() or platform.machine()}, {cores} cores"
        rows = run_experiment(out / "generalize.json", record, ready, _jobs(out, budget, config), n_jobs,
                              threads_per_job(n_jobs, backend), backend=backend, address=address, progress=progress,
                              desc=f"generalize --{mode}",
                              then=lambda: _then(out, budget, config, n_jobs, progress, backend, address))
        policies = _policies(config)
        write_outputs(out, config, budget, record, rows, layer=layer_of(config), random_episodes=RANDOM_EPISODES,
                      styles={p.name: p.style for p in policies}, learned=tuple(p.name for p in policies if p.learned))
        return out
