"""Sweeps: one result per grid point, plots, reuse, and the Ray backend."""

from __future__ import annotations

import csv
from pathlib import Path

import pytest

from uavma import Config, ConfigError
from uavma.experiments.sweep import grid_points, parse_grid, sweep


def test_parse_grid() -> None:
    g = parse_grid(["radio.covertness=0.01,0.05", "radio.antennas=2..4"])
    assert g == {"radio.covertness": [0.01, 0.05], "radio.antennas": [2, 3, 4]}
    assert len(grid_points(Config(), g)) == 6
    with pytest.raises(ConfigError, match="radio.covertness"):
        grid_points(Config(), parse_grid(["radio.covertness=0.1,1.5"]))
    with pytest.raises(ConfigError, match="--grid"):
        parse_grid(["radio.covertness"])


def _rows(out: Path) -> list[dict[str, str]]:
    with (out / "sweep.csv").open() as fh:
        return list(csv.DictReader(fh))


@pytest.mark.slow
def test_tiny_sweep_over_two_covertness_values(tmp_path: Path) -> None:
    out = sweep(tmp_path / "sw", parse_grid(["radio.covertness=0.05,0.2"]), ("Random",), seeds=1, episodes=2, jobs=2,
                progress=False)
    rows = _rows(out)
    assert sorted(float(r["radio.covertness"]) for r in rows) == [0.05, 0.2]
    assert all(r["method"] == "Random" for r in rows)
    assert (out / "sweep_radio_covertness.png").exists() and (out / "pareto.png").exists()
    # a stricter covertness can only make more slots non-covert for the same random actions
    by = {float(r["radio.covertness"]): float(r["covert_violations_mean"]) for r in rows}
    assert by[0.05] >= by[0.2]
    stamp = (out / "points" / "000" / "random" / "seed0" / "eval" / "metrics.json").stat().st_mtime_ns
    sweep(out, parse_grid(["radio.covertness=0.05,0.2"]), ("Random",), seeds=1, episodes=2, jobs=2, progress=False)
    assert (out / "points" / "000" / "random" / "seed0" / "eval" / "metrics.json").stat().st_mtime_ns == stamp


@pytest.mark.slow
def test_sweep_through_a_local_ray_instance(tmp_path: Path) -> None:
    import ray  # the [ray] extra is part of the test install (README, .ci/run): no skip

    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    try:
        out = sweep(tmp_path / "sw", parse_grid(["radio.covertness=0.05,0.2"]), ("Random",), seeds=1, episodes=2,
                    jobs=2, backend="ray", progress=False)
    finally:
        ray.shutdown()
    assert len(_rows(out)) == 2


@pytest.mark.slow
def test_warden_radius_sweep_draws_the_tradeoff(tmp_path: Path) -> None:
    # Random actions through the feasible layer: covert for every Warden position of each disc, so
    # a larger disc can only cost covert rate
    base = Config().with_overrides({"action.layer": "feasible"})
    out = sweep(tmp_path / "sw", parse_grid(["scenario.warden_radius=0,40"]), ("Random",), seeds=1, episodes=2, jobs=2,
                base=base, progress=False)
    rows = _rows(out)
    assert (out / "tradeoff_warden_radius.png").exists()
    by = {float(r["scenario.warden_radius"]): r for r in rows}
    assert float(by[40.0]["covert_violations_mean"]) == 0 and float(by[0.0]["covert_violations_mean"]) == 0
    assert float(by[40.0]["covert_sum_rate_mean"]) < float(by[0.0]["covert_sum_rate_mean"])


def test_keys_that_move_together() -> None:
    """``a+b=...`` gives both keys one value per point (the same, or one each with ``:``), and the
    grid's other keys combine with them as usual."""
    g = parse_grid(["reward.covert_penalty+reward.boundary_penalty=0.5,8", "reward.w_energy+reward.w_rate=0.5:2,1:1"])
    points = grid_points(Config(), g)
    assert points == [
        {"reward.covert_penalty": 0.5, "reward.boundary_penalty": 0.5, "reward.w_energy": 0.5, "reward.w_rate": 2},
        {"reward.covert_penalty": 0.5, "reward.boundary_penalty": 0.5, "reward.w_energy": 1, "reward.w_rate": 1},
        {"reward.covert_penalty": 8, "reward.boundary_penalty": 8, "reward.w_energy": 0.5, "reward.w_rate": 2},
        {"reward.covert_penalty": 8, "reward.boundary_penalty": 8, "reward.w_energy": 1, "reward.w_rate": 1},
    ]
    with pytest.raises(ConfigError, match="gives 3 values for 2 keys"):
        parse_grid(["reward.w_energy+reward.w_rate=1:2:3"])
    with pytest.raises(ConfigError, match="given twice"):
        parse_grid(["reward.w_energy+reward.w_rate=1", "reward.w_rate=2"])
    with pytest.raises(ConfigError, match="penalty: must be >= 0"):
        grid_points(Config(), parse_grid(["reward.covert_penalty+reward.boundary_penalty=-1"]))
