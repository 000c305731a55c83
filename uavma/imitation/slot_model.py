"""The learned slot model and its program ("Learned g + DP"): a network fitted to the experts'
slot values ``g(q)`` (:mod:`uavma.imitation.dataset`) predicts ``g`` of a layout it has never seen,
and the global Planner's dynamic program over that prediction (:func:`uavma.planner.dynamic.value_tables`)
is the policy.

Why ``g`` and not the action: a slot's value depends on where the UAV is relative to the nodes, the
covert user and the Warden, a smooth and local function that every cell of every training layout
samples (3,481 samples per layout, where a mission gives behaviour cloning 40), while the best move
depends on the whole layout and the time left. The program turns a good ``g`` into a good path
exactly, for any layout.

The policy acts on the observation alone: under ``path`` it carries the slot, the position and the
whole layout (:meth:`uavma.env.mission.MissionModel.path_state`). On the first observation of a
layout it predicts ``g`` on the grid and solves the program (the planning, tens of ms); every later
slot is a look-up of the best move (:class:`~uavma.imitation.expert.Expert` over the predicted ``g``).
"""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import nn

import uavma
from uavma._io import atomic_path
from uavma.env.mission import MissionModel, observation_dim
from uavma.imitation.dataset import ExpertData
from uavma.imitation.expert import Expert
from uavma.model.config import Config
from uavma.model.layout import Layout, with_layout
from uavma.model.system import SystemModel
from uavma.planner.dynamic import PositionGrid
from uavma.training.rundir import RunDir, RunError, read_checkpoint

__all__ = ["SlotModelHP", "SlotModel", "ProgramPolicy", "fit_slot_model", "load_slot_policy", "slot_features",
           "SLOT_MODEL_ALGO"]

#: ``run.json``'s ``algo`` of a slot model's run folder.
SLOT_MODEL_ALGO = "slot_model"
_FORMAT = "uavma-slot-model-v1"


@dataclass(frozen=True)
class SlotModelHP:
    """The slot model's settings."""

    hidden: tuple[int, ...] = (256, 256, 256)
    lr: float = 1e-3  # Adam, cosine-annealed to 0 over the steps
    batch_size: int = 1024
    steps: int = 20000
    validation: float = 0.1  # the last fraction of the training layouts, held back to measure the fit
    grid: float = 5.0  # m: the program's grid at decision time
    checkpoint_every: int = 2000

    def __post_init__(self) -> None:
        for key in ("batch_size", "steps", "checkpoint_every"):
            if getattr(self, key) < 1:
                raise ValueError(f"{key}: must be >= 1, got {getattr(self, key)!r}")
        if not 0 <= self.validation < 1:
            raise ValueError(f"validation: must be in [0, 1), got {self.validation!r}")
        if not (self.lr > 0 and self.grid > 0):
            raise ValueError(f"lr and grid: must be > 0, got {self.lr!r} and {self.grid!r}")


def slot_features(layout_xy: np.ndarray, uav_xy: np.ndarray, side: float, warden_radius: float | None = None
                  ) -> np.ndarray:
    """(K, 4(M+2)) float32 features of positions ``uav_xy`` (K, 2) in a layout (M+2, 2: nodes,
    covert user, Warden): for each entity its offset from the UAV, distance and log-distance, all
    over the area's side; the nodes nearest first (``g`` does not depend on their order).  With a
    ``warden_radius`` (m; layouts that carry one) three more: the radius, and the distance to the
    Warden's disc (its nearest point) and its log, as the Warden's."""
    d = np.asarray(layout_xy, dtype=np.float64)[None] - np.asarray(uav_xy, dtype=np.float64)[:, None]
    r = np.hypot(d[..., 0], d[..., 1])
    m = d.shape[1] - 2
    order = np.argsort(r[:, :m], axis=1, kind="stable")
    d = np.concatenate([np.take_along_axis(d[:, :m], order[..., None], 1), d[:, m:]], axis=1)
    r = np.concatenate([np.take_along_axis(r[:, :m], order, 1), r[:, m:]], axis=1)
    parts = [d.reshape(len(d), -1) / side, r / side, np.log1p(r) / 5.0]
    if warden_radius is not None:  # the disc's nearest point: where its largest gain is (physics.warden_disc)
        near = np.maximum(r[:, -1:] - warden_radius, 0.0)
        parts += [np.full_like(near, warden_radius / side), near / side, np.log1p(near) / 5.0]
    return np.concatenate(parts, axis=1).astype(np.float32)


def _radius(config: Config, layout: Layout) -> float | None:
    """The layout's Warden radius as a feature (m), or None where layouts carry none."""
    if not config.scenario.layouts_carry_radius:
        return None
    if layout.warden_radius is None:
        raise ValueError("layout: has no warden_radius, and the slot model's layouts carry one "
                         "(scenario.warden_radius_max > 0)")
    return float(layout.warden_radius)


def _side(config: Config) -> float:
    """The area's larger side, m: the features' scale."""
    system = SystemModel.from_config(config)
    return float(max(system.hi - system.lo))


def _network(inputs: int, hidden: tuple[int, ...], gen: torch.Generator | None = None) -> nn.Sequential:
    layers: list[nn.Module] = []
    for width in hidden:
        layers += [nn.Linear(inputs, width), nn.SiLU()]
        inputs = width
    net = nn.Sequential(*layers, nn.Linear(inputs, 1))
    if gen is not None:
        with torch.no_grad():
            for p in net.parameters():  # uniform in 1/sqrt(fan-in) for weights, 1/sqrt(fan-out) for biases
                bound = 1.0 / np.sqrt(p.shape[-1] if p.ndim > 1 else len(p))
                p.uniform_(-bound, bound, generator=gen)
    return net


class SlotModel:
    """``g`` of any layout of the config's node count, predicted at any positions."""

    def __init__(self, config: Config, net: nn.Sequential, hp: SlotModelHP, g_mean: float = 0.0,
                 g_std: float = 1.0) -> None:
        self.config, self.net, self.hp = config, net, hp
        self.g_mean, self.g_std = g_mean, g_std  # the network predicts (g - g_mean) / g_std
        self.side = _side(config)

    def predict(self, layout: Layout | np.ndarray, uav_xy: np.ndarray) -> np.ndarray:
        """g (...,) at positions (..., 2) m of ``layout`` (an array of its positions where layouts
        carry no Warden radius)."""
        if not isinstance(layout, Layout):
            layout = Layout.from_array(np.asarray(layout, dtype=np.float64))
        q = np.asarray(uav_xy, dtype=np.float64)
        x = slot_features(layout.as_array(), q.reshape(-1, 2), self.side, _radius(self.config, layout))
        with torch.inference_mode():
            out = self.net(torch.as_tensor(x)).squeeze(-1)
        return (self.g_mean + self.g_std * out.numpy().astype(np.float64)).reshape(q.shape[:-1])

    def expert(self, layout: Layout) -> Expert:
        """The program over the predicted ``g`` of ``layout`` on the model's grid (the planning)."""
        config = with_layout(self.config, layout)
        system = SystemModel.from_config(config)
        cells = PositionGrid.of(system, self.hp.grid)
        wanted = cells.visited(system)
        g = np.zeros(cells.shape)
        g[wanted] = self.predict(layout, cells.positions()[wanted])
        return Expert(config, g, self.hp.grid)

    def policy(self) -> "ProgramPolicy":
        return ProgramPolicy(self)


class ProgramPolicy:
    """``policy(obs)`` -> the path layer's action (2,) (module docstring); ``reset()`` forgets the
    layouts planned so far, ``last_planning_ms`` is the latest planning's wall time."""

    def __init__(self, model: SlotModel) -> None:
        self.model = model
        self.mission = MissionModel.from_config(model.config.with_overrides({"action.layer": "path"}))
        self._experts: dict[bytes, Expert] = {}
        self.last_planning_ms = float("nan")

    def reset(self) -> None:
        self._experts.clear()

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        obs = np.asarray(obs)
        if obs.ndim == 2:
            return np.stack([self(o) for o in obs])
        t, q, layout = self.mission.path_state(obs, self.mission.system)
        # the observation's float32 digits vary below a centimetre
        key = np.round(np.append(layout.as_array(), layout.warden_radius or 0.0), 2).tobytes()
        expert = self._experts.get(key)
        if expert is None:
            t0 = time.perf_counter()
            expert = self._experts[key] = self.model.expert(layout)
            self.last_planning_ms = 1e3 * (time.perf_counter() - t0)
        return expert.action(min(t, self.mission.horizon - 1), q).astype(np.float32)


def _samples(data: ExpertData, layouts: range, side: float) -> tuple[torch.Tensor, torch.Tensor]:
    """Every allowed cell of the given layouts: features and g."""
    system = SystemModel.from_config(data.layout_config(0))
    cells = PositionGrid.of(system, data.grid)
    wanted = cells.visited(system)
    q = cells.positions()[wanted]
    x = [slot_features(data.layouts[k].as_array(), q, side, _radius(data.config, data.layouts[k])) for k in layouts]
    y = [data.g[k][wanted].astype(np.float32) for k in layouts]
    return torch.as_tensor(np.concatenate(x)), torch.as_tensor(np.concatenate(y))


def fit_slot_model(data: ExpertData, out_dir: str | Path, hp: SlotModelHP | None = None, seed: int = 0,
                   progress: bool = True) -> Path:
    """Fit the slot model to ``data`` (the squared error of g, standardized, over every allowed cell of
    its training layouts), resuming from ``out_dir``'s checkpoint; the run folder ``out_dir``."""
    from tqdm.auto import tqdm

    hp = hp or SlotModelHP()
    run = RunDir(out_dir)
    if run.policy.exists():
        return run.path
    run.path.mkdir(parents=True, exist_ok=True)
    n = len(data.layouts)
    n_val = int(round(hp.validation * n)) if n > 1 else 0
    side = _side(data.config)
    x, y = _samples(data, range(n - n_val), side)
    xv, yv = _samples(data, range(n - n_val, n), side) if n_val else (x[:0], y[:0])
    g_mean, g_std = float(y.mean()), float(y.std()) or 1.0
    y, yv = (y - g_mean) / g_std, (yv - g_mean) / g_std
    gen = torch.Generator().manual_seed(seed)
    net = _network(x.shape[1], hp.hidden, gen)
    opt = torch.optim.Adam(net.parameters(), lr=hp.lr)
    sched = torch.optim.lr_scheduler.CosineAnnealingLR(opt, hp.steps)
    state_path, step, history = run.path / "checkpoints" / "last.pt", 0, []
    if state_path.exists():
        state = read_checkpoint(state_path)
        for obj, key in ((net, "net"), (opt, "opt"), (sched, "sched")):
            obj.load_state_dict(state[key])
        gen.set_state(state["gen"])
        step, history = state["step"], state["history"]
    t0 = time.perf_counter() - (history[-1]["seconds"] if history else 0.0)
    with tqdm(total=hp.steps, initial=step, desc="slot model", unit="step", disable=not progress,
              dynamic_ncols=True) as bar:
        while step < hp.steps:
            i = torch.randint(len(x), (hp.batch_size,), generator=gen)
            loss = (net(x[i]).squeeze(-1) - y[i]).square().mean()
            opt.zero_grad()
            loss.backward()
            opt.step()
            sched.step()
            step += 1
            bar.update(1)
            if step % hp.checkpoint_every == 0 or step == hp.steps:
                history.append({"step": step, "train_rmse": g_std * float(loss.detach().sqrt()),
                                "validation_rmse": g_std * _rmse(net, xv, yv), "seconds": time.perf_counter() - t0})
                bar.set_postfix(validation_rmse=f"{history[-1]['validation_rmse']:.4f}")
                with atomic_path(state_path) as tmp:
                    torch.save({"net": net.state_dict(), "opt": opt.state_dict(), "sched": sched.state_dict(),
                                "gen": gen.get_state(), "step": step, "history": history}, tmp)
    _save(run, data, net, hp, seed, {"layouts": n, "validation_layouts": n_val, "samples": len(x),
                                     "g_mean": g_mean, "g_std": g_std, "history": history})
    return run.path


def _rmse(net: nn.Sequential, x: torch.Tensor, y: torch.Tensor) -> float:
    if not len(x):
        return float("nan")
    with torch.inference_mode():
        return float((net(x).squeeze(-1) - y).square().mean().sqrt())


def _save(run: RunDir, data: ExpertData, net: nn.Sequential, hp: SlotModelHP, seed: int,
          info: dict[str, Any]) -> None:
    config = data.config.with_overrides({"action.layer": "path"})
    config.save(run.config)
    run.save(run.policy, {"format": _FORMAT, "hp": asdict(hp), "net": net.state_dict(),
                          "inputs": net[0].in_features, "g_mean": info["g_mean"], "g_std": info["g_std"]})
    run.write_meta({"algo": SLOT_MODEL_ALGO, "variant": "full", "env_id": uavma.ENV_ID, "seed": seed,
                    "status": "finished", "obs_dim": observation_dim(config), "act_dim": 2, "hp": asdict(hp),
                    "trained_by": "slot_model", "slot_model": {**info, "data_grid_m": data.grid}, "episodes": 0})


def load_slot_policy(run_dir: str | Path, grid: float | None = None) -> tuple[Config, str, ProgramPolicy]:
    """``(config, variant, policy)`` of a slot model's run folder, as :func:`uavma.training.load_policy`;
    ``grid`` (m) the program's grid at decision time in place of the fit's ``SlotModelHP.grid``."""
    run = RunDir(run_dir)
    if not run.policy.exists():
        raise RunError(f"run directory {str(run.path)!r}: no policy.pt (the slot model is not fitted yet)")
    saved = run.load(run.policy, _FORMAT)
    hp = SlotModelHP(**{**saved["hp"], "hidden": tuple(saved["hp"]["hidden"]), **({"grid": grid} if grid else {})})
    net = _network(saved["inputs"], hp.hidden)
    net.load_state_dict(saved["net"])
    config = Config.from_file(run.config)
    return config, "full", SlotModel(config, net, hp, saved["g_mean"], saved["g_std"]).policy()
