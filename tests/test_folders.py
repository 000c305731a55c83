"""The experiments' folder layouts: what the drivers write is what the collectors read."""

from __future__ import annotations

from pathlib import Path

from uavma import Config
from uavma.experiments.reproduce import QUICK, reproduction_jobs
from uavma.reporting.folders import GeneralizationFolder, ReproductionFolder
from uavma.reporting.methods import method_by_name


def test_every_reproduction_job_is_found_again_by_its_method_and_seed(tmp_path: Path) -> None:
    jobs = reproduction_jobs(tmp_path, QUICK, Config(), layers=("paper", "solved"))
    for job in jobs:
        Path(job.run_dir).mkdir(parents=True)
    (tmp_path / "runs" / "solved" / "not_a_method" / "seed0").mkdir(parents=True)  # skipped
    found = sorted((m.name, seed, str(path)) for m, seed, path in ReproductionFolder(tmp_path).seed_dirs())
    assert found == sorted((j.method, j.seed, j.run_dir) for j in jobs)
    # the Planner once, outside the layers; every trained method once per layer
    assert sum(j.method == "Planner" for j in jobs) == QUICK.seeds
    sac = method_by_name("SAC")
    assert ReproductionFolder(tmp_path).run_dir(sac, "solved", 2) == tmp_path / "runs/solved/sac/seed2"


def test_a_folder_without_runs_has_none(tmp_path: Path) -> None:
    assert list(ReproductionFolder(tmp_path / "missing").seed_dirs()) == []


def test_generalization_missions_are_per_policy_seed_and_layout(tmp_path: Path) -> None:
    folder = GeneralizationFolder(tmp_path)
    assert folder.run_dir("MoE-SAC (preset)", 1) == tmp_path / "runs/moe_sac_preset/seed1"
    assert folder.mission_dir("FT", 0, 7) == tmp_path / "evaluations/ft/seed0/layout07"
    assert folder.mission_dir("Planner", 3, 7) == tmp_path / "planner/layout07"  # one plan per layout
    paths = {folder.mission_dir(p, s, i) for p in ("MoE-SAC", "FT") for s in range(2) for i in range(3)}
    assert len(paths) == 12
