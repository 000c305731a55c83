"""The methods of the paper's evaluation (SPEC §8, paper §VI) and how each is produced."""

from __future__ import annotations

import re
from dataclasses import dataclass

__all__ = ["Method", "METHODS", "method_by_name", "method_for_run", "DRL_ALGORITHMS", "SYSTEM_BASELINES",
           "VARIANT_OPTIMA"]


@dataclass(frozen=True)
class Method:
    name: str  # as in the paper's figures
    algo: str  # training algorithm ("moe-sac", "sac", "td3", "ddpg", "random") or "planner"
    variant: str  # environment variant
    color: str  # one colour per method in every figure
    marker: str

    @property
    def slug(self) -> str:
        """Folder name of the method's runs."""
        return slug(self.name)


def slug(name: str) -> str:
    """The folder name of a method or policy: ``MoE-SAC (preset)`` -> ``moe_sac_preset``."""
    return re.sub(r"[^a-z0-9]+", "_", name.lower()).strip("_")



# Colours: a colour-blind-safe palette (Okabe-Ito), fixed per method across all figures.
METHODS: tuple[Method, ...] = (
    Method("MoE-SAC", "moe-sac", "full", "#D55E00", "o"),
    Method("SAC", "sac", "full", "#0072B2", "s"),
    Method("TD3", "td3", "full", "#009E73", "^"),
    Method("DDPG", "ddpg", "full", "#CC79A7", "v"),
    Method("FAP", "moe-sac", "fixed_antenna", "#E69F00", "D"),
    Method("FT", "moe-sac", "fixed_trajectory", "#56B4E9", "P"),
    Method("Random", "random", "full", "#7F7F7F", "x"),
    Method("Planner", "planner", "full", "#000000", "*"),
    # each variant's own optimum (the global Planner of that variant): FAP and FT are read against them
    Method("Planner (FAP)", "planner", "fixed_antenna", "#555555", "D"),
    Method("Planner (FT)", "planner", "fixed_trajectory", "#999999", "P"),
)

#: The Planner of each variant: what a method of that variant is read against (its own optimum).
VARIANT_OPTIMA = {"full": "Planner", "fixed_antenna": "Planner (FAP)", "fixed_trajectory": "Planner (FT)"}

#: Methods of the "training" figure (paper Fig. training): the DRL algorithms and Random.
DRL_ALGORITHMS = ("MoE-SAC", "SAC", "TD3", "DDPG", "Random")
#: Methods of the "approaches" figure (paper Fig. performance comparison).
SYSTEM_BASELINES = ("MoE-SAC", "FAP", "FT", "Random")


def method_by_name(name: str) -> Method:
    for m in METHODS:
        if m.name.lower() == name.lower() or m.slug == name.lower():
            return m
    raise KeyError(name)


def method_for_run(algo: str, variant: str) -> Method:
    """The method a training run of ``algo`` on ``variant`` belongs to (e.g. moe-sac on FT -> FT)."""
    for m in METHODS:
        if m.algo == algo and m.variant == variant:
            return m
    return Method(f"{algo} ({variant})", algo, variant, "#333333", ".")
