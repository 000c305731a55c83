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


@pytest.mark.parametrize("layer, variant", [("path", "full"), ("solved", "full"), ("solved", "fixed_antenna")])
def test_a_replayed_evaluation_is_the_policys_own(tmp_path: Path, capsys, layer, variant) -> None:
    """``uavma evaluate RUN --replay`` flies the saved mission again without the policy: under these
    layers it gives what evaluating the policy gives (the same solvers here), and keeps the saved
    metrics' other fields; under the paper's layer it is refused in one line."""
    small = ["--set", "scenario.slots=6", "--set", "scenario.destination=[80,80]", "--set", f"action.layer={layer}"]
    run = tmp_path / "run"
    assert main(["train", "--algo", "sac", "--episodes", "3", "--variant", variant, *small, "--out", str(run)]) == 0
    assert main(["evaluate", str(run)]) == 0
    policy = json.loads((run / "eval" / "metrics.json").read_text())
    assert main(["evaluate", str(run), "--replay"]) == 0
    replayed = json.loads((run / "eval" / "metrics.json").read_text())
    for key in ("objective", "reward", "harvested_energy_J", "covert_sum_rate", "propulsion_energy_J"):
        assert replayed[key] == pytest.approx(policy[key], rel=1e-9, abs=1e-12), key
    assert replayed["policy"] == policy["policy"] and replayed["reached"] == policy["reached"]
    paper = tmp_path / "paper"
    assert main(["train", "--algo", "random", "--episodes", "2", *small[:4], "--out", str(paper)]) == 0
    assert main(["evaluate", "--policy", "random", "--out", str(paper / "eval")]) == 0
    capsys.readouterr()
    assert main(["evaluate", str(paper), "--replay"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "paper" in err
