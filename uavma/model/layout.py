"""Layouts of the ground entities: the config's own, random ones per episode, and the held-out set.

A :class:`Layout` is where the IoT nodes, the covert user and the Warden stand.  With
``scenario.randomize_layout: true`` the environment draws a new one at every ``reset(seed=...)``
(:func:`draw_layout`): each entity uniformly in the area, every two of nodes, covert user, Warden,
start and destination at least ``scenario.min_separation`` apart (rejection sampling).  Start,
destination and the number of nodes stay the config's, so the observation and action spaces do
not change and the destination stays reachable.

:func:`heldout_layouts` is the named, seeded set of evaluation layouts (:data:`HELDOUT_NAME`).
It comes from its own seed, and :func:`draw_layout` rejects any draw that equals one of them, so
training never sees a held-out layout.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any, NamedTuple

import numpy as np

from uavma.errors import ConfigError
from uavma.model.config import Config

__all__ = ["Layout", "layout_of", "with_layout", "draw_layout", "heldout_layouts", "heldout_name", "HELDOUT_NAME",
           "HELDOUT_COUNT"]

Point = tuple[float, float]

#: Name and size of the held-out evaluation set (a different name would be a different set).
HELDOUT_NAME = "heldout-v1"
HELDOUT_COUNT = 20
#: Entropy of the held-out set's generator (fixed; training seeds go through other SeedSequences).
_HELDOUT_ENTROPY = 0x5EED_0F_4E1D_0007_AB1E
_HELDOUT_RADIUS_ENTROPY = _HELDOUT_ENTROPY + 1
#: Rejection sampling gives up after this many draws (the config check is only a necessary condition).
_MAX_TRIES = 10_000


class Layout(NamedTuple):
    """Positions (x, y) in m of the IoT nodes, the covert user and the Warden, and, where the
    layout has its own (``scenario.warden_radius_max > 0``), the radius (m) of the disc the Warden
    is known to lie in; ``None`` leaves the config's ``scenario.warden_radius``."""

    iot_nodes: tuple[Point, ...]
    covert_user: Point
    warden: Point
    warden_radius: float | None = None

    def as_array(self) -> np.ndarray:
        """(M+2, 2): nodes, covert user, Warden (the entity order of :class:`uavma.model.physics.SystemModel`)."""
        return np.array([*self.iot_nodes, self.covert_user, self.warden], dtype=np.float64)

    @classmethod
    def from_array(cls, xy: np.ndarray) -> "Layout":
        pts = [(float(x), float(y)) for x, y in np.asarray(xy, dtype=np.float64)]
        return cls(tuple(pts[:-2]), pts[-2], pts[-1])

    def to_dict(self) -> dict[str, Any]:
        d: dict[str, Any] = {"iot_nodes": [list(p) for p in self.iot_nodes], "covert_user": list(self.covert_user),
                             "warden": list(self.warden)}
        if self.warden_radius is not None:
            d["warden_radius"] = self.warden_radius
        return d


def layout_of(config: Config) -> Layout:
    """The layout written in ``config`` (with its Warden radius where layouts carry one)."""
    s = config.scenario
    return Layout(tuple(s.iot_nodes), s.covert_user, s.warden, s.warden_radius if s.layouts_carry_radius else None)


def with_layout(config: Config, layout: Layout) -> Config:
    """``config`` with this layout written in and ``randomize_layout`` off: a fixed-layout scenario
    that ``evaluate_plan``, the Planner and the environment accept as any other."""
    if len(layout.iot_nodes) != config.num_iot:
        raise ConfigError(f"layout: has {len(layout.iot_nodes)} IoT nodes, the config {config.num_iot}")
    radius = config.scenario.warden_radius if layout.warden_radius is None else float(layout.warden_radius)
    s = dataclasses.replace(config.scenario, iot_nodes=tuple(layout.iot_nodes), covert_user=tuple(layout.covert_user),
                            warden=tuple(layout.warden), randomize_layout=False, warden_radius=radius)
    return dataclasses.replace(config, scenario=s)


def _separated(points: np.ndarray, fixed: np.ndarray, min_separation: float) -> bool:
    allp = np.vstack([points, fixed])
    diff = allp[:, None, :] - allp[None, :, :]
    dist = np.sqrt((diff * diff).sum(-1))
    np.fill_diagonal(dist, np.inf)
    return bool(dist.min() >= min_separation)


def _draw(config: Config, rng: np.random.Generator) -> np.ndarray:
    s = config.scenario
    x0, x1, y0, y1 = s.area
    fixed = np.array([s.start, s.destination], dtype=np.float64)
    k = config.num_iot + 2
    for _ in range(_MAX_TRIES):
        xy = np.column_stack([rng.uniform(x0, x1, k), rng.uniform(y0, y1, k)])
        if _separated(xy, fixed, s.min_separation):
            return xy
    raise ConfigError(f"scenario.min_separation: no layout with {k} entities {s.min_separation:g} m apart (and from "
                      "start and destination) " f"found in {_MAX_TRIES} draws; lower it")


def draw_layout(config: Config, rng: np.random.Generator) -> Layout:
    """A random layout (uniform in the area, pairwise ``min_separation`` apart, also from start and
    destination) from ``rng``; never one of :func:`heldout_layouts`.  With
    ``scenario.warden_radius_max > 0`` its Warden radius is then drawn uniformly in [0, that]
    (after the positions, so a layout's positions do not depend on it)."""
    held = np.stack([h.as_array() for h in heldout_layouts(config)])
    while True:
        xy = _draw(config, rng)
        if not np.any(np.all(np.abs(held - xy) <= 1e-6, axis=(1, 2))):
            layout = Layout.from_array(xy)
            r_max = config.scenario.warden_radius_max
            return layout._replace(warden_radius=float(rng.uniform(0.0, r_max))) if r_max > 0 else layout


def heldout_layouts(config: Config, count: int = HELDOUT_COUNT) -> list[Layout]:
    """The held-out evaluation set :data:`HELDOUT_NAME` for ``config``'s area, start, destination,
    node count and separation: ``count`` layouts from a fixed seed of their own.  With
    ``scenario.warden_radius_max > 0`` (:func:`heldout_name`) the same positions, each with a Warden
    radius drawn uniformly in [0, that] from a second fixed seed."""
    s = config.scenario
    key = (tuple(s.area), tuple(s.start), tuple(s.destination), config.num_iot, float(s.min_separation), int(count))
    if key not in _HELDOUT_CACHE:
        rng = np.random.default_rng(np.random.SeedSequence(_HELDOUT_ENTROPY))
        _HELDOUT_CACHE[key] = tuple(_draw(config, rng) for _ in range(count))
    layouts = [Layout.from_array(xy) for xy in _HELDOUT_CACHE[key]]
    if s.layouts_carry_radius:
        radii = np.random.default_rng(np.random.SeedSequence(_HELDOUT_RADIUS_ENTROPY)).uniform(size=count)
        layouts = [h._replace(warden_radius=float(s.warden_radius_max * u))
                   for h, u in zip(layouts, radii, strict=True)]
    return layouts


def heldout_name(config: Config) -> str:
    """The held-out set's name: :data:`HELDOUT_NAME`, with the radii's range where layouts carry one."""
    r_max = config.scenario.warden_radius_max
    return f"{HELDOUT_NAME}, Warden radius U[0, {r_max:g}] m" if r_max > 0 else HELDOUT_NAME


_HELDOUT_CACHE: dict[tuple, tuple[np.ndarray, ...]] = {}


def min_distance(layout: Layout, config: Config) -> float:
    """The smallest distance between two of the layout's entities, start and destination (m)."""
    s = config.scenario
    pts = np.vstack([layout.as_array(), [s.start, s.destination]])
    d = np.sqrt(((pts[:, None] - pts[None]) ** 2).sum(-1))
    np.fill_diagonal(d, math.inf)
    return float(d.min())
