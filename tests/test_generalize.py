"""``uavma generalize`` at a tiny budget, and seeing a mission (beam maps, ``uavma animate``)."""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path

import numpy as np
import pytest
from _disc import dense_rho

from uavma import Config, ConfigError
from uavma.cli import main
from uavma.experiments.generalize import generalize, policies_of
from uavma.model.layout import heldout_layouts
from uavma.reporting.folders import GeneralizationFolder
from uavma.reporting.maps import beam_maps, load_mission


@pytest.fixture(scope="module")
def tiny(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("gen") / "g"
    # a 10 m Planner grid: its tables are 1/16 of the 2.5 m ones, and nothing here depends on the grid
    generalize(out, mode="quick", episodes=2, layouts=2, planner_restarts=1, planner_iterations=40, jobs=2,
               progress=False, imitation_layouts=2, slot_model_steps=50, planner_grid=10.0)
    return out


@pytest.mark.slow
def test_tiny_generalization_writes_tables_figures_and_report(tiny: Path) -> None:
    with (tiny / "layouts.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    names = [p.name for p in policies_of("path")] + ["Planner"]
    assert {"Straight line", "BC", "DAgger", "Learned g + DP"} <= set(names) and "FT" not in names  # FT: no action
    assert sorted({(r["policy"], r["layout"]) for r in rows}) == sorted((n, str(i)) for n in names for i in range(2))
    layouts = heldout_layouts(Config().with_overrides({"scenario.randomize_layout": True}), 2)
    for r in rows:
        i = int(r["layout"])
        planner = json.loads((tiny / "planner" / f"layout{i:02d}" / "metrics.json").read_text())
        assert float(r["planner_objective"]) == pytest.approx(planner["objective"])
        if float(r["planner_objective"]) > 0:
            assert float(r["fraction_of_planner"]) == pytest.approx(float(r["objective"]) / planner["objective"])
        if r["policy"] != "Planner":
            # the feasible layer: every mission covert and arriving, whatever the (untrained) policy does
            assert float(r["covert_violations"]) == 0 and float(r["reached"]) == 1
            where = GeneralizationFolder(tiny).mission_dir(r["policy"], 0, i)
            saved = json.loads((where / "metrics.json").read_text())
            if r["policy"] == "Straight line":  # a plan of the layout's own config
                assert list(Config.from_file(where / "config.yaml").scenario.warden) == list(layouts[i].warden)
            else:
                assert saved["layout_positions"]["warden"] == list(layouts[i].warden)
        if r["policy"] not in ("Random", "Planner", "Straight line"):
            # path layer: the decisions plus one batched slot solve, and with one solve per slot
            assert 0 < float(r["decision_ms"]) < 1000 and saved["decision_ms"] == float(r["decision_ms"])
            assert 0 < saved["decision_per_slot_ms"] < 1000
            assert saved["decision_slot_ms"] == pytest.approx(saved["decision_per_slot_ms"] / 40)
            # the program over the slot model plans on the layout's first slot, inside its decision time
            planning = saved["planning_ms"]
            assert (0 < planning < saved["decision_ms"]) if r["policy"] == "Learned g + DP" else math.isnan(planning)
    for name in ("objective_vs_planner", "trajectories"):
        assert (tiny / "figures" / f"{name}.png").stat().st_size > 1000
    report = (tiny / "report.md").read_text()
    assert "## Targets" in report and "| policy | missions |" in report
    assert "RMSE of g, validation layouts" in report  # the slot model's fit (slot_model.csv)


@pytest.mark.slow
def test_generalization_resumes_without_redoing_work(tiny: Path) -> None:
    marker = tiny / "evaluations" / "sac" / "seed0" / "layout01" / "metrics.json"
    before = (marker.stat().st_mtime_ns, (tiny / "runs" / "sac" / "seed0" / "progress.csv").stat().st_mtime_ns)
    report = (tiny / "report.md").read_text().split("## Summary")[1]
    generalize(
        tiny, mode="quick", episodes=2, layouts=2, planner_restarts=1, planner_iterations=40, jobs=2, progress=False,
        imitation_layouts=2, slot_model_steps=50, planner_grid=10.0,
    )
    assert (marker.stat().st_mtime_ns, (tiny / "runs" / "sac" / "seed0" / "progress.csv").stat().st_mtime_ns) == before
    assert (tiny / "report.md").read_text().split("## Summary")[1] == report
    with pytest.raises(ConfigError, match="another budget or config"):
        generalize(
            tiny, mode="quick", episodes=3, layouts=2, planner_restarts=1, planner_iterations=40, jobs=2,
            progress=False, imitation_layouts=2, slot_model_steps=50, planner_grid=10.0,
        )


@pytest.mark.slow
def test_beam_maps_are_the_physics_received_power(tiny: Path) -> None:
    mission = load_mission(tiny / "planner" / "layout00")
    assert (
        mission.config.scenario.warden
        == heldout_layouts(Config().with_overrides({"scenario.randomize_layout": True}), 2)[0].warden
    )
    t = 7
    energy, covert = beam_maps(mission, t)
    # one grid point by hand: h = sqrt(beta0 / d^2) exp(j 2 pi / lambda x c), c = horizontal / d (paper)
    s = mission.config.scenario
    q = np.asarray(s.start) + mission.velocity[:t].sum(axis=0) * s.slot_duration
    n = energy.shape[0]
    i, j = 20, 45
    p = np.array([np.linspace(0, 300, n)[j], np.linspace(0, 300, n)[i]])
    horizontal = np.hypot(*(p - q))
    d = math.hypot(horizontal, s.altitude)
    h = math.sqrt(1e-4 / d**2) * np.exp(1j * 2 * np.pi / 0.125 * mission.antenna_x[t] * horizontal / d)
    assert energy[i, j] == pytest.approx(abs(np.vdot(h, mission.w_e[t])) ** 2, rel=1e-9)
    assert covert[i, j] == pytest.approx(abs(np.vdot(h, mission.w_c[t])) ** 2, rel=1e-9)


@pytest.mark.slow
def test_animate_writes_one_frame_per_slot_and_rejects_bad_output(tiny: Path, tmp_path: Path, capsys) -> None:
    from PIL import Image

    gif = tmp_path / "mission.gif"
    assert main(["animate", str(tiny / "planner" / "layout01"), "--out", str(gif)]) == 0
    with Image.open(gif) as image:
        assert image.n_frames == 40
    assert main(["animate", str(tiny / "planner" / "layout01"), "--out", str(tmp_path / "m.mp4")]) == 2
    assert "--out: must end in .gif" in capsys.readouterr().err
    assert (
        main(["plot", str(tiny / "planner" / "layout01"), "--beam-map-slots", "0,39", "--out", str(tmp_path / "bm")])
        == 0
    )
    assert (tmp_path / "bm" / "beam_map.png").exists()
    assert (
        main(["plot", str(tiny / "planner" / "layout01"), "--beam-map-slots", "40", "--out", str(tmp_path / "bm")]) == 2
    )


#: A small scenario whose layouts carry a Warden radius (0-15 m): the benchmark over discs at a tiny budget.
SMALL_DISC = {"scenario.area": [0, 100, 0, 100], "scenario.destination": [90, 90], "scenario.min_separation": 20.0,
              "scenario.iot_nodes": [[20, 60], [60, 80], [70, 20], [85, 55]], "scenario.covert_user": [30, 80],
              "scenario.warden": [85, 15], "scenario.warden_radius_max": 15.0}


@pytest.mark.slow
def test_over_each_layouts_own_disc_the_benchmark_plans_learns_and_stays_covert(tmp_path) -> None:
    """``generalize`` where every layout draws its Warden radius: the rows that fly one layout at a
    time, the Planner and the dataset over each layout's own disc, and every mission covert over it
    as a Warden at 1,000 random positions of that disc checks it (the physics, not the solvers)."""
    from uavma.imitation.dataset import training_layout
    from uavma.model.layout import with_layout
    from uavma.model.physics import detection_error

    config = Config().with_overrides(SMALL_DISC)
    out = generalize(tmp_path / "g", mode="quick", config=config, layouts=1, planner_restarts=1,
                     planner_iterations=20, jobs=1, progress=False, imitation_layouts=2, slot_model_steps=50,
                     planner_grid=10.0)
    with (out / "layouts.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    assert sorted(r["policy"] for r in rows) == ["Learned g + DP", "Planner", "Random", "Straight line"]
    randomized = config.with_overrides({"scenario.randomize_layout": True, "action.layer": "path"})
    layout = heldout_layouts(randomized, 1)[0]
    assert 0 < layout.warden_radius < 15
    folder = GeneralizationFolder(out)
    planned = Config.from_file(folder.mission_dir("Planner", 0, 0) / "config.yaml")
    assert planned.scenario.warden_radius == layout.warden_radius  # the Planner plans over the layout's own disc
    for k in range(2):  # the dataset: training layout k's table over its own disc
        with np.load(out / "expert_data" / f"layout{k:05d}.npz") as f:
            assert float(f["warden_radius"]) == training_layout(randomized, k).warden_radius
    assert "U[0, 15] m" in (out / "report.md").read_text()
    rng = np.random.default_rng(0)
    case = with_layout(randomized, layout)
    for r in rows:
        assert float(r["covert_violations"]) == 0 and float(r["reached"]) == 1
        if r["policy"] in ("Planner", "Random"):
            continue
        where = folder.mission_dir(r["policy"], 0, 0)
        if r["policy"] != "Straight line":
            saved = json.loads((where / "metrics.json").read_text())
            assert saved["layout_positions"]["warden_radius"] == layout.warden_radius
        with np.load(where / "plan.npz") as plan:
            x, w_c, w_e = plan["antenna_x"], plan["w_c"], plan["w_e"]
        xy = np.loadtxt(where / "trajectory.csv", delimiter=",", skiprows=1)[:, 1:3]  # t, x, y, z
        for t in range(len(x)):  # 1,000 Warden positions of the layout's own disc per slot
            rho = dense_rho(case, xy[t], x[t], w_c[t], w_e[t], rng, 1_000)
            assert detection_error(rho, xp=np).min() >= 1.0 - case.radio.covertness
