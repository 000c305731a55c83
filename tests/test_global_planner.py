"""The global Planner (SPEC §12): the dynamic program against brute-force enumeration, its value
against the replayed plan, the variants' order, the table kept on disk, and the command."""

from __future__ import annotations

import numpy as np
import pytest

from uavma import Config
from uavma.cli import main
from uavma.model.propulsion import propulsion_energy
from uavma.model.reward import RewardModel
from uavma.model.system import SystemModel
from uavma.planner import plan
from uavma.planner.dynamic import PositionGrid, move_offsets, solve_program

#: A small mission: 8 slots over a 100 m square, a 10 m grid (121 cells).
SMALL = Config().with_overrides({
    "scenario.area": [0, 100, 0, 100], "scenario.start": [0, 0], "scenario.destination": [90, 90],
    "scenario.slots": 8, "scenario.max_speed": 25, "scenario.arrival_radius": 10,
    "scenario.iot_nodes": [[20, 60], [70, 30]], "scenario.covert_user": [40, 80], "scenario.warden": [80, 60],
})


def _brute_force(system: SystemModel, reward: RewardModel, grid: PositionGrid, g: np.ndarray) -> float:
    """The best plan by enumerating every sequence of moves between allowed cells."""
    offsets = move_offsets(grid.spacing, system.max_speed * system.slot_duration)
    velocity = offsets * (grid.spacing / system.slot_duration)
    cost = np.asarray(reward.objective(0.0, 0.0, propulsion_energy(velocity, system.slot_duration, system.uav_power,
                                                                   xp=np)))
    allowed, final = grid.allowed(system), grid.final(system) & grid.allowed(system)
    best = -np.inf

    def walk(t: int, cell: tuple[int, int], total: float) -> None:
        nonlocal best
        if t == system.slots:
            if final[cell]:
                best = max(best, total)
            return
        for o, c in zip(offsets, cost, strict=True):
            nxt = (cell[0] + int(o[0]), cell[1] + int(o[1]))
            if 0 <= nxt[0] < grid.shape[0] and 0 <= nxt[1] < grid.shape[1] and allowed[nxt]:
                walk(t + 1, nxt, total + g[cell] + c)

    walk(0, grid.start_cell, 0.0)
    return best


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_the_program_against_brute_force_enumeration(seed) -> None:
    config = Config().with_overrides({
        "scenario.area": [0, 25, 0, 25], "scenario.start": [0, 0], "scenario.destination": [20, 15],
        "scenario.slots": 4, "scenario.max_speed": 8, "scenario.arrival_radius": 6,
        "scenario.iot_nodes": [[10, 10]], "scenario.covert_user": [5, 20], "scenario.warden": [20, 5]})
    system = SystemModel.from_config(config)
    reward = RewardModel.from_system(system, config.reward)
    grid = PositionGrid.of(system, 5.0)
    g = np.random.default_rng(seed).uniform(0.0, 2.0, grid.shape)
    program = solve_program(system, reward, grid, g)
    assert program.value == pytest.approx(_brute_force(system, reward, grid, g), rel=1e-12)
    # the extracted plan has that value: g along its cells plus its moves' objectives
    speed = np.linalg.norm(program.velocity, axis=-1)
    assert (speed <= system.max_speed * (1 + 1e-12)).all()
    moves = reward.objective(0.0, 0.0, propulsion_energy(program.velocity, system.slot_duration, system.uav_power,
                                                         xp=np))
    along = sum(g[tuple(c)] for c in program.cells[:-1])
    assert along + moves.sum() == pytest.approx(program.value, rel=1e-12)


@pytest.fixture(scope="module")
def small_plans(tmp_path_factory):
    out = tmp_path_factory.mktemp("global")
    full = plan(SMALL, grid=10.0, out_dir=out / "full", progress=False, iterations=40)
    fap = plan(SMALL, variant="fixed_antenna", grid=10.0, out_dir=out / "fap", progress=False, iterations=40)
    return out, full, fap


@pytest.mark.parametrize("spacing", [5.0, 2.5])
def test_the_value_tables_are_scipys_grey_dilation_bit_for_bit(spacing) -> None:
    """The compiled recursion against the same recursion by ``scipy.ndimage.grey_dilation`` (the
    moves' objectives as the structuring element, symmetric in o -> -o), on the preset's grid."""
    from scipy import ndimage

    from uavma.planner.dynamic import value_tables

    config = Config()
    system = SystemModel.from_config(config)
    reward = RewardModel.from_system(system, config.reward)
    grid = PositionGrid.of(system, spacing)
    g = np.random.default_rng(int(spacing * 10)).uniform(-1.0, 2.0, grid.shape)
    got = value_tables(system, reward, grid, g)
    offsets, cost = got.offsets, got.cost
    r = int(np.abs(offsets).max())
    footprint, structure = np.zeros((2 * r + 1,) * 2, dtype=bool), np.zeros((2 * r + 1,) * 2)
    footprint[offsets[:, 0] + r, offsets[:, 1] + r] = True
    structure[offsets[:, 0] + r, offsets[:, 1] + r] = cost
    allowed = grid.allowed(system)
    expected = np.where(grid.final(system) & allowed, 0.0, -np.inf)
    np.testing.assert_array_equal(got.tables[system.slots], expected)
    for t in range(system.slots - 1, -1, -1):
        best = ndimage.grey_dilation(expected, footprint=footprint, structure=structure, mode="constant",
                                     cval=-np.inf)
        expected = np.where(allowed, g + best, -np.inf)
        np.testing.assert_array_equal(got.tables[t], expected)


def test_the_program_value_is_the_replayed_plans_objective(small_plans) -> None:
    _, full, fap = small_plans
    for result in (full, fap):
        info = result.program
        assert result.method == "global" and info["grid_m"] == 10.0
        assert info["replay_objective"] == pytest.approx(info["value"], rel=1e-9)
        assert info["relative_gap"] <= 1e-9
        # the result is the better of the program's replay and the local method started from it
        assert result.mission.objective == pytest.approx(max(info["value"], info["local_objective"]), rel=1e-12)
        assert result.mission.plan.feasible, result.mission.plan.violated_constraints()


def test_the_fap_program_is_never_above_the_full_one(small_plans) -> None:
    _, full, fap = small_plans
    # the same grid and moves; g of the fixed ULA is never above g of the solved antennas
    assert fap.program["value"] <= full.program["value"] + 1e-12


def test_the_table_is_reused_by_a_rerun_and_by_a_grid_of_half_the_spacing(small_plans) -> None:
    out, full, _ = small_plans
    again = plan(SMALL, grid=10.0, out_dir=out / "full", progress=False, iterations=40)
    assert again.program["table_computed"] == 0 and again.program["table_reused"] == full.program["cells"]
    assert again.mission.objective == full.mission.objective
    finer = plan(SMALL, grid=5.0, out_dir=out / "full", progress=False, iterations=1)
    # every cell of the 10 m grid is a cell of the 5 m grid
    assert finer.program["table_reused"] == full.program["cells"]
    assert finer.program["table_computed"] == finer.program["cells"] - full.program["cells"]
    assert finer.program["value"] >= full.program["value"] - 1e-12  # the finer grid holds the coarser's plans


def test_fixed_trajectory_flies_the_straight_line_with_solved_slots() -> None:
    result = plan(SMALL, variant="fixed_trajectory", progress=False)
    np.testing.assert_allclose(result.mission.velocity, (np.array([90.0, 90.0]) / (8 * 1.0))[None].repeat(8, 0))
    assert result.mission.plan.feasible and result.layer == "none"


def test_plan_command_global(tmp_path) -> None:
    assert main(["plan", "--set", "scenario.slots=8", "--set", "scenario.area=[0,100,0,100]", "--set",
                 "scenario.destination=[90,90]", "--set", "scenario.max_speed=25", "--set",
                 "scenario.iot_nodes=[[20,60],[70,30]]", "--set", "scenario.covert_user=[40,80]", "--set",
                 "scenario.warden=[80,60]", "--grid", "10", "--iterations", "5", "--out", str(tmp_path / "p")]) == 0
    import json

    metrics = json.loads((tmp_path / "p" / "metrics.json").read_text())
    assert metrics["planner_method"] == "global" and metrics["program"]["grid_m"] == 10.0


def test_a_grid_with_no_arriving_plan_is_a_user_error(tmp_path, capsys) -> None:
    code = main(["plan", "--set", "scenario.slots=8", "--set", "scenario.area=[0,100,0,100]", "--set",
                 "scenario.destination=[93,93]", "--set", "scenario.max_speed=20", "--set",
                 "scenario.arrival_radius=2", "--set", "scenario.iot_nodes=[[20,60],[70,30]]", "--set",
                 "scenario.covert_user=[40,80]", "--set", "scenario.warden=[80,60]", "--grid", "30",
                 "--out", str(tmp_path / "p")])
    assert code == 2 and "--grid: no plan on a grid of 30 m" in capsys.readouterr().err


def test_the_local_method_on_ray_is_a_user_error_and_writes_nothing(tmp_path, capsys) -> None:
    code = main(["plan", "--method", "local", "--backend", "ray", "--out", str(tmp_path / "p")])
    assert code == 2 and "--backend ray: only the global method's slot table" in capsys.readouterr().err
    assert not (tmp_path / "p").exists()


@pytest.mark.slow
def test_the_table_on_a_local_ray_instance_is_the_local_workers_bit_for_bit(tmp_path, monkeypatch) -> None:
    import ray  # the [ray] extra is part of the test install (README, .ci/run): no skip

    from uavma.planner import table

    monkeypatch.setattr(table, "CHUNK", 40)  # 121 cells: 4 chunks, 4 tasks
    system = SystemModel.from_config(SMALL)
    cells = PositionGrid.of(system, 10.0).positions().reshape(-1, 2)
    local = table.slot_table(SMALL, "full", cells, tmp_path / "local", workers=2, progress=False)

    def here(*args, **kwargs):
        raise AssertionError("a chunk was solved outside Ray")

    # from here on this process (and local worker processes) may not solve; Ray's workers import their own
    monkeypatch.setattr(table, "solve_cells", here)
    monkeypatch.setattr("uavma._procs.process_context", here)
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    try:
        on_ray = table.slot_table(SMALL, "full", cells, tmp_path / "ray", workers=2, progress=False, backend="ray")
        chunks = sorted((tmp_path / "ray" / "slot_table" / "full").glob("chunk_*.npz"))
        chunks[-1].unlink()  # as if the run had been killed before its last chunk
        resumed = table.slot_table(SMALL, "full", cells, tmp_path / "ray", workers=2, progress=False,
                                   backend="ray")
    finally:
        ray.shutdown()
    assert (on_ray.computed, resumed.computed, resumed.reused) == (121, 121 - 120, 120)
    for got in (on_ray, resumed):
        for name in ("antenna_x", "w_c", "w_e", "value"):
            np.testing.assert_array_equal(getattr(got, name), getattr(local, name))
    # the same files: chunk k holds the same positions and slots on either backend
    for a, b in zip(sorted((tmp_path / "local" / "slot_table" / "full").glob("chunk_*.npz")), chunks, strict=True):
        with np.load(a) as fa, np.load(b) as fb:
            assert all(np.array_equal(fa[k], fb[k]) for k in fa.files)
