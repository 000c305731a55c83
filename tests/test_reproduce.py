"""The reproduction at a tiny budget: every figure and table, and resuming after a kill."""

from __future__ import annotations

import csv
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from _proctree import alive, descendants

from uavma.experiments.reproduce import DEFAULT_LAYERS, reproduce
from uavma.reporting.methods import METHODS


@pytest.mark.slow
def test_tiny_reproduction_writes_every_figure_and_table(tmp_path: Path) -> None:
    out = reproduce(tmp_path / "rep", mode="quick", episodes=3, seeds=1, jobs=2, planner_restarts=1,
                    planner_iterations=150, planner_grid=10.0, progress=False)
    for name in ("approaches", "training", "trajectory"):
        for layer in DEFAULT_LAYERS:
            for ext in ("png", "pdf"):
                path = out / "figures" / f"{name}_{layer}.{ext}"
                assert path.exists() and path.stat().st_size > 1000, path
    with (out / "results.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    # one row per method and layer (FT has no action under path), each variant's Planner once
    learned = [m for m in METHODS if m.algo != "planner"]
    planners = [(m.name, "none") for m in METHODS if m.algo == "planner"]
    assert [(r["method"], r["layer"]) for r in rows] == [
        (m.name, layer) for layer in DEFAULT_LAYERS for m in learned
        if not (layer == "path" and m.variant == "fixed_trajectory")] + planners
    for r in rows:
        for key in ("reward_mean", "harvested_energy_uJ_mean", "sum_rate_mean", "covert_sum_rate_mean",
                    "propulsion_energy_kJ_mean", "covert_violations_mean", "arrival_mean", "wall_s_mean"):
            assert math.isfinite(float(r[key])), (r["method"], key)
    assert DEFAULT_LAYERS == ("paper", "path")
    # the path layer guarantees covertness and arrival, whatever the (barely trained) policy does
    for r in rows:
        if r["layer"] == "path":
            assert float(r["covert_violations_mean"]) == 0 and float(r["arrival_mean"]) == 1, r["method"]
    report = (out / "report.md").read_text()
    for layer in DEFAULT_LAYERS:
        assert f"![training](figures/training_{layer}.png)" in report and f"### Under the `{layer}` layer" in report
    assert report.count("| claim | verdict | measured |") == 2
    with (out / "optimality_gap.csv").open() as fh:
        gap = list(csv.DictReader(fh))
    assert [(r["method"], r["layer"]) for r in gap] == [(r["method"], r["layer"]) for r in rows]
    planner = next(r for r in gap if r["method"] == "Planner")
    assert float(planner["fraction_of_planner"]) == 1.0 and "reward_mean" in gap[0]
    # FAP is read against the FAP Planner, the full-variant methods against the Planner
    fap_planner = float(next(r for r in gap if r["method"] == "Planner (FAP)")["objective_mean"])
    fap = next(r for r in gap if r["method"] == "FAP" and r["layer"] == "path")
    assert float(fap["fraction_of_own_optimum"]) == pytest.approx(float(fap["objective_mean"]) / fap_planner)
    moe = next(r for r in gap if r["method"] == "MoE-SAC" and r["layer"] == "path")
    assert float(moe["fraction_of_own_optimum"]) == pytest.approx(float(moe["fraction_of_planner"]))
    # every training run wrote the SPEC §8 columns for each episode, under its own layer
    with (out / "runs" / "path" / "moe_sac" / "seed0" / "config.yaml").open() as fh:
        assert "layer: path" in fh.read()
    with (out / "runs" / "paper" / "moe_sac" / "seed0" / "progress.csv").open() as fh:
        header = next(csv.reader(fh))
    assert header[:9] == ["episode", "reward", "harvested_energy_J", "sum_rate", "covert_sum_rate",
                          "propulsion_energy_J", "covert_violations", "reached", "wall_s"]
    # redrawing from the saved files gives the same table
    from uavma.cli import main

    before = {name: (out / name).read_text() for name in ("results.csv", "report.md")}
    assert main(["plot", str(out)]) == 0
    assert {name: (out / name).read_text() for name in before} == before


@pytest.mark.slow
def test_killed_reproduction_resumes_and_reuses_finished_runs(tmp_path: Path) -> None:
    out = tmp_path / "rep"
    cmd = [sys.executable, "-m", "uavma", "reproduce", "--episodes", "60", "--methods", "Random,SAC", "--layers",
           "paper", "--jobs", "2", "--out", str(out)]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    runs = out / "runs" / "paper"
    random_eval = runs / "random" / "seed0" / "eval" / "metrics.json"
    sac_progress = runs / "sac" / "seed0" / "progress.csv"
    sac_checkpoint = runs / "sac" / "seed0" / "checkpoints" / "last.pt"
    deadline = time.time() + 240
    try:
        # two workers: the short Random run finishes while SAC trains; kill as soon as Random is
        # done and SAC has written its first checkpoint (episode 25 of 60), so the kill lands
        # mid-run however fast the machine is
        while time.time() < deadline:
            if random_eval.exists() and sac_checkpoint.exists():
                break
            assert proc.poll() is None, "reproduction ended before it could be killed"
            time.sleep(0.02)
        else:
            pytest.fail("reproduction made no progress")
    finally:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()
    assert not (runs / "sac" / "seed0" / "eval" / "metrics.json").exists()
    random_mtime = (runs / "random" / "seed0" / "progress.csv").stat().st_mtime_ns
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr[-2000:]
    assert (runs / "random" / "seed0" / "progress.csv").stat().st_mtime_ns == random_mtime  # reused, untouched
    with sac_progress.open() as fh:
        episodes = [int(r["episode"]) for r in csv.DictReader(fh)]
    assert episodes == list(range(1, 61)) or episodes == list(range(60))  # resumed: no gap, no duplicate
    assert (out / "report.md").exists()


@pytest.mark.slow
@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")
@pytest.mark.parametrize("stop", ["ctrl-c", "kill -9"])
def test_a_stopped_reproduction_leaves_no_worker_running(tmp_path: Path, stop: str) -> None:
    """Ctrl-C in a terminal (SIGINT to the whole process group) ends the command at once with exit
    130, though two trainings run and more are queued; SIGKILL to the command alone takes its
    workers with it (under forkserver their OS parent is the fork server, not the command)."""
    cmd = [sys.executable, "-m", "uavma", "reproduce", "--episodes", "100000", "--seeds", "3", "--methods", "SAC",
           "--layers", "paper", "--jobs", "2", "--out", str(tmp_path / "rep")]
    # SIGINT back to its default, which Python turns into KeyboardInterrupt (a backgrounded pytest ignores it)
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    runs, below = tmp_path / "rep" / "runs" / "paper" / "sac", set()
    try:
        deadline = time.monotonic() + 120
        while not all((runs / f"seed{s}" / "progress.csv").exists() for s in (0, 1)):  # both workers are training
            assert proc.poll() is None, "reproduction ended before it could be stopped"
            assert time.monotonic() < deadline, "reproduction made no progress"
            time.sleep(0.1)
        below = descendants(proc.pid)  # the fork server, two workers (and the resource tracker)
        if stop == "ctrl-c":
            os.killpg(proc.pid, signal.SIGINT)
            assert proc.wait(timeout=30) == 130  # 100,000 episodes per run would take days
        else:
            os.kill(proc.pid, signal.SIGKILL)
            proc.wait(timeout=30)
        assert not alive(below, within_s=10.0)
        assert not (runs / "seed2").exists()  # the queued run never started
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        for pid in alive(descendants(proc.pid) | below):  # a failed test must not leave trainings running
            os.kill(pid, signal.SIGKILL)


@pytest.mark.slow
def test_reproduction_through_a_local_ray_instance(tmp_path: Path) -> None:
    import ray  # the [ray] extra is part of the test install (README, .ci/run): no skip

    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    try:
        out = reproduce(tmp_path / "rep", mode="quick", episodes=2, seeds=1, jobs=2, methods=("Random", "SAC"),
                        layers=("paper", "feasible"), backend="ray", progress=False)
    finally:
        ray.shutdown()
    with (out / "results.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    assert [(r["method"], r["layer"]) for r in rows] == [("SAC", "paper"), ("Random", "paper"), ("SAC", "feasible"),
                                                         ("Random", "feasible")]
    assert (out / "runs" / "feasible" / "sac" / "seed0" / "eval" / "metrics.json").exists()
