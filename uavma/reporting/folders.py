"""Where an experiment keeps its runs: the folder layouts of ``uavma reproduce`` and ``uavma
generalize``, named once.

The drivers write through these objects and the collectors and plots read through them, so a
layout changes in one place.  (One training run's own files are :class:`uavma.training.rundir.RunDir`.)

::

    reproduction:    ROOT/runs/<layer>/<method>/seed<k>/    a training run (Random: its evaluation)
                     ROOT/runs/planner/seed<k>/             the Planner's plan (layer-independent)
                     ROOT/runs/<method>/seed<k>/            read too: the one-layer layout of old folders
    generalization:  ROOT/runs/<policy>/seed<k>/                            training runs
                     ROOT/evaluations/<policy>/seed<k>/layout<ii>/          a policy's held-out mission
                     ROOT/planner/layout<ii>/                               the Planner's plan of layout ii
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Iterator

from uavma.model.config import ACTION_LAYERS
from uavma.reporting.methods import Method, method_by_name, slug

__all__ = ["ReproductionFolder", "GeneralizationFolder"]

_PLANNER = "Planner"


@dataclass(frozen=True)
class ReproductionFolder:
    """The runs of one reproduction (or of one sweep point's reproduction)."""

    root: Path

    def __post_init__(self) -> None:
        object.__setattr__(self, "root", Path(self.root))

    @property
    def runs(self) -> Path:
        return self.root / "runs"

    def run_dir(self, method: Method, layer: str | None, seed: int) -> Path:
        """``method``'s run of ``seed`` under ``layer`` (``None``: the Planner, which has no layer)."""
        folder = self.runs / method.slug if layer is None else self.runs / layer / method.slug
        return folder / f"seed{seed}"

    def seed_dirs(self) -> Iterator[tuple[Method, int, Path]]:
        """Every saved run, as ``(method, seed, folder)``, by layer folder, method and seed; folders
        that name no method are skipped.  The layer is the run's own (its config), not the folder's."""
        if not self.runs.is_dir():
            return
        for child in sorted(self.runs.iterdir()):
            method_dirs = sorted(d for d in child.iterdir() if d.is_dir()) if child.name in ACTION_LAYERS else [child]
            for method_dir in method_dirs:
                try:
                    method = method_by_name(method_dir.name)
                except KeyError:
                    continue
                for seed_dir in sorted(method_dir.glob("seed*")):
                    yield method, int(seed_dir.name[4:]), seed_dir


@dataclass(frozen=True)
class GeneralizationFolder:
    """The runs and held-out missions of one generalization benchmark; policies by their table name."""

    root: Path

    def __post_init__(self) -> None:
        object.__setattr__(self, "root", Path(self.root))

    def run_dir(self, policy: str, seed: int) -> Path:
        """``policy``'s training run of ``seed``."""
        return self.root / "runs" / slug(policy) / f"seed{seed}"

    def mission_dir(self, policy: str, seed: int, layout: int) -> Path:
        """Where ``policy``'s mission on held-out layout ``layout`` is saved (the Planner's plan too)."""
        if policy == _PLANNER:
            return self.root / "planner" / f"layout{layout:02d}"
        return self.root / "evaluations" / slug(policy) / f"seed{seed}" / f"layout{layout:02d}"
