"""Behaviour cloning and DAgger (Ross, Gordon and Bagnell 2011) from the global Planner's experts,
under ``action.layer: path``.

Round 0 flies every training layout's expert (:class:`~uavma.imitation.expert.Expert`) in the
vector environment: its states and actions are behaviour cloning's data, and the policy fitted to
them is saved as ``bc``.  Each later round flies the current policy on the same layouts, labels
every state it visits with its layout's expert, adds them to the data and refits: DAgger, saved as
``dagger``.  The policy is SAC's actor (a tanh-Gaussian MLP) fitted by the squared error of its
deterministic action, and each is saved as a SAC run folder, so that ``uavma evaluate`` and the
benchmarks load it like any trained policy.  A checkpoint after every round lets a run resume.
"""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any, Callable

import numpy as np
import torch

import uavma
from uavma._io import atomic_path
from uavma.agents.networks import GaussianActor
from uavma.agents.sac import SACHP
from uavma.env.mission import observation_dim
from uavma.env.vector import CovertWPTVectorEnv
from uavma.imitation.dataset import ExpertData
from uavma.imitation.expert import Expert
from uavma.model.reward import RewardModel
from uavma.model.system import SystemModel
from uavma.training.rundir import POLICY_FORMAT, RunDir, read_checkpoint

__all__ = ["ImitationHP", "imitate", "rollout"]


@dataclass(frozen=True)
class ImitationHP:
    """The imitation learners' settings (one set for behaviour cloning and DAgger)."""

    hidden: tuple[int, ...] = (256, 256)
    lr: float = 1e-3
    batch_size: int = 256
    steps: int = 3000  # gradient steps per round
    rounds: int = 4  # DAgger rounds after behaviour cloning
    envs: int = 50  # training layouts flown side by side

    def __post_init__(self) -> None:
        for key in ("batch_size", "steps", "envs"):
            if getattr(self, key) < 1:
                raise ValueError(f"{key}: must be >= 1, got {getattr(self, key)!r}")
        if self.rounds < 0:
            raise ValueError(f"rounds: must be >= 0, got {self.rounds!r}")
        if not self.lr > 0:
            raise ValueError(f"lr: must be > 0, got {self.lr!r}")


def rollout(data: ExpertData, experts: list[Expert], first: int,
            policy: Callable[[np.ndarray], np.ndarray] | None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Fly training layouts ``first .. first + len(experts) - 1`` under ``path``, with ``policy``
    (None: the experts themselves): the observations (K*T, D), the experts' actions there (K*T, 2)
    and each mission's objective (K,)."""
    config = data.config.with_overrides({"action.layer": "path"})
    env = CovertWPTVectorEnv(len(experts), config)
    obs, _ = env.reset(seed=first)  # sub-environment i flies training layout first + i
    seen, labels = [], []
    for t in range(env.model.horizon):
        label = np.stack([e.action(t, q) for e, q in zip(experts, env.uav_xy, strict=True)])
        seen.append(obs)
        labels.append(label.astype(np.float32))  # flown in float64: the expert's plan exactly
        obs, _, terminated, _, info = env.step(label if policy is None else policy(obs))
    assert terminated.all()
    m = info["episode_metrics"]
    reward = RewardModel.from_system(SystemModel.from_config(config), config.reward)
    objective = reward.objective(m["harvested_energy_J"], m["covert_sum_rate"], m["propulsion_energy_J"])
    # (T, K, .) -> (K*T, .), a layout's slots together
    return (np.swapaxes(np.stack(seen), 0, 1).reshape(-1, obs.shape[-1]),
            np.swapaxes(np.stack(labels), 0, 1).reshape(-1, 2), np.asarray(objective))


def _fit(actor: GaussianActor, opt: torch.optim.Optimizer, obs: np.ndarray, labels: np.ndarray, hp: ImitationHP,
         gen: torch.Generator) -> float:
    x, y = torch.as_tensor(obs), torch.as_tensor(labels)
    loss = torch.tensor(float("nan"))
    for _ in range(hp.steps):
        i = torch.randint(len(x), (hp.batch_size,), generator=gen)
        loss = (actor.deterministic(x[i]) - y[i]).square().sum(-1).mean()
        opt.zero_grad()
        loss.backward()
        opt.step()
    return float(loss.detach())


def _policy(actor: GaussianActor) -> Callable[[np.ndarray], np.ndarray]:
    @torch.inference_mode()
    def act(obs: np.ndarray) -> np.ndarray:
        return actor.deterministic(torch.as_tensor(obs, dtype=torch.float32)).numpy()
    return act


def _save_run(run_dir: Path, data: ExpertData, actor: GaussianActor, hp: ImitationHP, seed: int,
              info: dict[str, Any]) -> None:
    """A SAC run folder holding ``actor`` (module docstring)."""
    run = RunDir(run_dir)
    run.path.mkdir(parents=True, exist_ok=True)
    config = data.config.with_overrides({"action.layer": "path"})
    config.save(run.config)
    sac_hp = asdict(SACHP(actor_hidden=hp.hidden))
    obs_dim, act_dim = observation_dim(config), 2
    run.save(run.policy, {"format": POLICY_FORMAT, "algo": "sac", "obs_dim": obs_dim, "act_dim": act_dim,
                          "hp": sac_hp, "actor": actor.state_dict()})
    run.write_meta({"algo": "sac", "variant": "full", "env_id": uavma.ENV_ID, "seed": seed, "status": "finished",
                    "obs_dim": obs_dim, "act_dim": act_dim, "hp": sac_hp, "trained_by": info["method"],
                    "imitation": {**asdict(hp), **info}, "episodes": 0})


def imitate(data: ExpertData, out_dir: str | Path, hp: ImitationHP | None = None, seed: int = 0,
            progress: bool = True) -> dict[str, Path]:
    """Behaviour cloning and DAgger on ``data``'s layouts (module docstring); their run folders
    ``out_dir/bc/seed<seed>`` and ``out_dir/dagger/seed<seed>`` (the latter keeps the checkpoint)."""
    from tqdm.auto import tqdm

    hp = hp or ImitationHP()
    out = Path(out_dir)
    gen = torch.Generator().manual_seed(seed)
    config = data.config.with_overrides({"action.layer": "path"})
    actor = GaussianActor(observation_dim(config), 2, hp.hidden, gen)
    opt = torch.optim.Adam(actor.parameters(), lr=hp.lr)
    runs = {"bc": out / "bc" / f"seed{seed}", "dagger": out / "dagger" / f"seed{seed}"}
    state_path = runs["dagger"] / "checkpoints" / "rounds.pt"
    obs = np.zeros((0, observation_dim(config)), np.float32)
    labels = np.zeros((0, 2), np.float32)
    history: list[dict[str, Any]] = []
    if state_path.exists():
        state = read_checkpoint(state_path)
        actor.load_state_dict(state["actor"])
        opt.load_state_dict(state["opt"])
        gen.set_state(state["gen"])
        obs, labels, history = state["obs"].numpy(), state["labels"].numpy(), state["history"]
    n = len(data.layouts)
    batches = [range(k, min(k + hp.envs, n)) for k in range(0, n, hp.envs)]
    with tqdm(total=hp.rounds + 1, initial=len(history), desc="imitate", unit="round", disable=not progress,
              dynamic_ncols=True) as bar:
        for r in range(len(history), hp.rounds + 1):
            t0 = time.perf_counter()
            policy = None if r == 0 else _policy(actor)
            parts = []
            for b in batches:
                experts = [Expert(data.layout_config(k), data.g[k], data.grid) for k in b]
                parts.append(rollout(data, experts, b.start, policy))
            obs = np.concatenate([obs, *(p[0] for p in parts)])
            labels = np.concatenate([labels, *(p[1] for p in parts)])
            flown = np.concatenate([p[2] for p in parts])
            loss = _fit(actor, opt, obs, labels, hp, gen)
            history.append({"round": r, "flown_objective_mean": float(flown.mean()), "samples": len(obs),
                            "loss": loss, "round_s": time.perf_counter() - t0})
            with atomic_path(state_path) as tmp:
                torch.save({"actor": actor.state_dict(), "opt": opt.state_dict(), "gen": gen.get_state(),
                            "obs": torch.from_numpy(obs), "labels": torch.from_numpy(labels), "history": history}, tmp)
            if r == 0:
                _save_run(runs["bc"], data, actor, hp, seed, {"method": "bc", "history": list(history)})
            bar.update(1)
            bar.set_postfix(flown=f"{flown.mean():.2f}", loss=f"{loss:.4f}")
    _save_run(runs["dagger"], data, actor, hp, seed, {"method": "dagger", "history": history})
    return runs
