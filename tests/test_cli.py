"""The command line: evaluate the Random baseline, print the resolved config."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from uavma import Config, evaluate_plan
from uavma.cli import main


def test_evaluate_random_prints_and_saves(tmp_path: Path, capsys) -> None:
    code = main(["evaluate", "--policy", "random", "--seed", "4", "--out", str(tmp_path / "ev")])
    out = capsys.readouterr().out
    assert code == 0
    for key in ("reward", "harvested_energy_J", "sum_rate", "covert_sum_rate", "propulsion_energy_J",
                "covert_violations", "reached"):
        assert key in out
    metrics = json.loads((tmp_path / "ev" / "metrics.json").read_text())
    plan = np.load(tmp_path / "ev" / "plan.npz")
    # the saved plan reproduces the saved metrics through evaluate_plan
    m = evaluate_plan(Config(), plan["velocity"], plan["w_c"], plan["w_e"], plan["antenna_x"])
    assert metrics["harvested_energy_J"] == pytest.approx(m.total_harvested_energy, rel=1e-12)
    assert metrics["total_harvested_energy"] == m.total_harvested_energy
    assert metrics["covert_violations"] == m.covert_violations
    rows = (tmp_path / "ev" / "trajectory.csv").read_text().splitlines()
    assert rows[0] == "t,x_m,y_m,z_m" and len(rows) == 42


def test_evaluate_needs_exactly_one_source(capsys) -> None:
    assert main(["evaluate"]) == 2
    assert capsys.readouterr().err.startswith("uavma: error: give either a RUN_DIR or --policy random")


def test_variant_and_set_options(capsys) -> None:
    assert main(["evaluate", "--policy", "random", "--variant", "fixed_trajectory", "--set", "scenario.slots=20"]) == 0
    assert "reached" in capsys.readouterr().out
    assert main(["config", "--set", "radio.antennas=4"]) == 0
    out = capsys.readouterr().out
    assert "antennas: 4" in out and "observation dim 58" in out
    assert main(["evaluate", "--policy", "random", "--variant", "nope"]) == 2


def test_reproduce_command_defaults_to_the_drivers_layers() -> None:
    from uavma.cli.reproduce import reproduce
    from uavma.experiments.reproduce import DEFAULT_LAYERS

    layers = next(p for p in reproduce.params if p.name == "layers")
    assert tuple(layers.default.split(",")) == DEFAULT_LAYERS
