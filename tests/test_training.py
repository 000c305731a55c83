"""The shared training loop: run directory, CSV, determinism, checkpoints, resume, CLI."""

from __future__ import annotations

import csv
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import torch

import uavma
from uavma._io import LOCK_NAME
from uavma.cli import main
from uavma.env.rollout import METRIC_COLUMNS, run_episode
from uavma.training import RunError, load_policy, run_status, train

REQUIRED = ["episode", "reward", "harvested_energy_J", "sum_rate", "covert_sum_rate", "propulsion_energy_J",
            "covert_violations", "reached", "wall_s"]
SMALL = {
    "sac": {"critic_hidden": (32, 32), "actor_hidden": (32, 32), "batch_size": 32, "learning_starts": 50},
    "moe-sac": {"critic_hidden": (32, 32), "expert_hidden": 16, "batch_size": 32, "learning_starts": 50},
    "td3": {"critic_hidden": (32, 32), "actor_hidden": (32, 32), "batch_size": 32, "learning_starts": 50},
    "ddpg": {"critic_hidden": (32, 32), "actor_hidden": (32, 32), "batch_size": 32, "learning_starts": 50},
    "random": {},
}


def _rows(run_dir: Path) -> list[dict[str, str]]:
    with open(run_dir / "progress.csv", encoding="utf-8") as fh:
        return list(csv.DictReader(fh))


def _without_wall(rows: list[dict[str, str]]) -> list[dict[str, str]]:
    return [{k: v for k, v in r.items() if k != "wall_s"} for r in rows]


@pytest.mark.parametrize("algo", list(SMALL))
def test_short_run_writes_the_run_directory(algo: str, tmp_path: Path) -> None:
    out = train(algo, tmp_path / "run", episodes=3, seed=1, hp=SMALL[algo], progress=False, checkpoint_every=2)
    assert out == tmp_path / "run" and run_status(out) == "finished"
    for name in ("config.yaml", "run.json", "progress.csv", "policy.pt", "checkpoints/last.pt"):
        assert (out / name).is_file(), name
    assert uavma.Config.from_file(out / "config.yaml") == uavma.Config()
    with open(out / "progress.csv", encoding="utf-8") as fh:
        header = next(csv.reader(fh))
    assert header[: len(REQUIRED)] == REQUIRED
    rows = _rows(out)
    assert [int(r["episode"]) for r in rows] == [0, 1, 2]
    assert [int(r["steps"]) for r in rows] == [40, 80, 120]
    for r in rows:
        for key in METRIC_COLUMNS:
            assert np.isfinite(float(r[key])), key
        assert r["reached"] in ("0", "1")
        assert int(r["covert_violations"]) in range(41)
    assert float(rows[0]["wall_s"]) < float(rows[1]["wall_s"]) < float(rows[2]["wall_s"])
    meta = json.loads((out / "run.json").read_text())
    assert (meta["algo"], meta["variant"], meta["seed"], meta["episodes"], meta["episodes_done"], meta["status"],
            meta["threads"]) == (algo, "full", 1, 3, 3, "finished", 1)
    if algo != "random":
        assert int(rows[-1]["updates"]) == 120 - SMALL[algo]["learning_starts"] + 1
        assert np.isfinite(float(rows[-1]["critic_loss"]))
    if algo == "moe-sac":
        usage = [float(rows[-1][f"expert_usage_{i}"]) for i in range(8)]
        assert sum(usage) == pytest.approx(1.0, abs=1e-5) and min(usage) >= 0
    # the one evaluation path: the deterministic policy through run_episode
    config, variant, policy = load_policy(out)
    episode = run_episode(uavma.make_env(config, variant), policy)
    assert set(METRIC_COLUMNS) <= set(episode.metrics) and episode.trajectory.shape == (41, 3)
    action = policy(np.zeros(69, np.float32))
    assert action.shape == (27,) and np.all(np.abs(action) <= 1)


@pytest.mark.parametrize("algo", ["sac", "moe-sac"])
def test_fixed_seed_gives_the_same_csv_twice(algo: str, tmp_path: Path) -> None:
    a = train(algo, tmp_path / "a", episodes=3, seed=5, hp=SMALL[algo], progress=False)
    b = train(algo, tmp_path / "b", episodes=3, seed=5, hp=SMALL[algo], progress=False)
    c = train(algo, tmp_path / "c", episodes=3, seed=6, hp=SMALL[algo], progress=False)
    assert _without_wall(_rows(a)) == _without_wall(_rows(b))
    assert _without_wall(_rows(a)) != _without_wall(_rows(c))


@pytest.mark.parametrize("algo", ["moe-sac", "td3"])
def test_resume_reproduces_the_uninterrupted_run(algo: str, tmp_path: Path) -> None:
    hp = {**SMALL[algo], "learning_starts": 100}  # the checkpoint after episode 2 (80 steps) falls inside the warm-up
    full = train(algo, tmp_path / "full", episodes=5, seed=2, hp=hp, progress=False, checkpoint_every=2)
    part = train(algo, tmp_path / "part", episodes=2, seed=2, hp=hp, progress=False, checkpoint_every=2)
    assert len(_rows(part)) == 2
    train(algo, part, episodes=5, seed=2, hp=hp, progress=False, checkpoint_every=2, resume=True)
    assert _without_wall(_rows(part)) == _without_wall(_rows(full))
    assert json.loads((part / "run.json").read_text())["episodes_done"] == 5


def test_resume_after_kill_9_continues_from_the_checkpoint(tmp_path: Path) -> None:
    out = tmp_path / "killed"
    cmd = [sys.executable, "-m", "uavma", "train", "--algo", "sac", "--episodes", "500", "--checkpoint-every", "3",
           "--no-progress", "--out", str(out)]
    for key, value in SMALL["sac"].items():
        cmd += ["--hp", f"{key}={list(value) if isinstance(value, tuple) else value}"]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    try:
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline:
            if (
                (out / "run.json").exists()
                and json.loads((out / "run.json").read_text()).get("episodes_done", 0) >= 3
                and len(_rows(out)) >= 4
            ):
                break
            assert proc.poll() is None, proc.stderr.read().decode()
            time.sleep(0.05)
        else:
            pytest.fail("no checkpoint within 120 s")
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait()
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert run_status(out) == "running"
    before = _rows(out)
    checkpoint = torch.load(out / "checkpoints" / "last.pt", weights_only=True)
    k = checkpoint["episodes_done"]
    assert k >= 3 and k % 3 == 0 and len(before) >= k
    assert main(["train", "--resume", str(out), "--episodes", str(k + 2), "--no-progress"]) == 0
    after = _rows(out)
    assert [int(r["episode"]) for r in after] == list(range(k + 2))
    assert after[:k] == before[:k]  # the checkpoint's rows, untouched (wall_s included)
    if len(before) > k:  # the episode after the checkpoint is replayed identically
        assert _without_wall(after[k : k + 1]) == _without_wall(before[k : k + 1])
    assert run_status(out) == "finished"


def test_finished_run_is_left_alone_and_existing_runs_are_protected(tmp_path: Path) -> None:
    out = train("ddpg", tmp_path / "r", episodes=2, hp=SMALL["ddpg"], progress=False)
    # the lock file records its last holder; the run's own files must not be touched
    stamps = {p: p.stat().st_mtime_ns for p in out.rglob("*") if p.is_file() and p.name != LOCK_NAME}
    assert train("ddpg", out, episodes=2, hp=SMALL["ddpg"], progress=False, resume=True) == out
    assert {p: p.stat().st_mtime_ns for p in out.rglob("*") if p.is_file() and p.name != LOCK_NAME} == stamps
    with pytest.raises(RunError, match="already holds a finished run"):
        train("ddpg", out, episodes=2, progress=False)
    with pytest.raises(RunError, match="algo: the run"):
        train("td3", out, episodes=2, progress=False, resume=True)
    with pytest.raises(RunError, match="variant: the run"):
        train("ddpg", out, episodes=2, variant="fixed_antenna", progress=False, resume=True)
    with pytest.raises(RunError, match="hp: differs"):
        train("ddpg", out, episodes=2, hp={"lr": 1e-3}, progress=False, resume=True)
    with pytest.raises(RunError, match="episodes: must be"):
        train("ddpg", tmp_path / "x", episodes=0)
    assert not (tmp_path / "x").exists()


def test_only_termination_stops_bootstrapping(tmp_path: Path) -> None:
    """Pendulum's time limit (truncated) is stored as not-terminated; CovertWPT's last slot as terminated."""
    hp = {"critic_hidden": (8,), "actor_hidden": (8,), "learning_starts": 10_000, "buffer_size": 1000}
    pend = train("sac", tmp_path / "pend", env_id="Pendulum-v1", episodes=1, hp=hp, progress=False)
    cwpt = train("sac", tmp_path / "cwpt", episodes=2, hp=hp, progress=False)
    for run, obs_dim, act_dim, expected in (
        (pend, 3, 1, np.zeros(200)),
        (cwpt, 69, 27, np.tile(np.r_[np.zeros(39), 1.0], 2)),
    ):
        buffer = torch.load(run / "checkpoints" / "last.pt", weights_only=True)["buffer"]
        terminated = buffer["rows"][:, obs_dim + act_dim + 1].numpy()
        np.testing.assert_array_equal(terminated, expected)
    rows = _rows(pend)
    assert (
        len(rows) == 1 and rows[0]["reward"] != "" and rows[0]["harvested_energy_J"] == "" and rows[0]["reached"] == ""
    )
    with pytest.raises(RunError, match="Pendulum-v1"):
        load_policy(pend)


def test_evaluation_acts_with_one_torch_thread_whatever_the_caller_uses(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """The thread count changes a policy's actions in the last bits, so `uavma evaluate` (run with
    the machine's default count) would report other metrics than a reproduction's one-thread job:
    the policy acts with one thread, and the caller's count comes back."""
    from uavma.experiments import evaluation

    run = train(
        "sac",
        tmp_path / "run",
        episodes=1,
        hp={"critic_hidden": (8,), "actor_hidden": (8,), "learning_starts": 10},
        progress=False,
    )
    seen: list[int] = []
    real = evaluation.run_episode
    monkeypatch.setattr(
        evaluation,
        "run_episode",
        lambda env, policy, **kw: (seen.append(torch.get_num_threads()), real(env, policy, **kw))[1],
    )
    previous = torch.get_num_threads()
    try:
        torch.set_num_threads(2)
        with_two = evaluation.evaluate_run(run, tmp_path / "two")
        assert seen == [1] and torch.get_num_threads() == 2
        torch.set_num_threads(1)
        with_one = evaluation.evaluate_run(run, tmp_path / "one")
    finally:
        torch.set_num_threads(previous)
    assert with_two.metrics == with_one.metrics
    assert (tmp_path / "two" / "metrics.json").read_text() == (tmp_path / "one" / "metrics.json").read_text()


def test_cli_train_and_evaluate(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "cli"
    assert (
        main(
            [
                "train",
                "--algo",
                "td3",
                "--variant",
                "fixed_antenna",
                "--episodes",
                "2",
                "--out",
                str(out),
                "--no-progress",
                "--hp",
                "critic_hidden=[16]",
                "--hp",
                "actor_hidden=[16]",
                "--hp",
                "learning_starts=30",
            ]
        )
        == 0
    )
    assert "2 episodes, 80 steps" in capsys.readouterr().out
    assert json.loads((out / "run.json").read_text())["variant"] == "fixed_antenna"
    assert main(["evaluate", str(out)]) == 0
    metrics = json.loads((out / "eval" / "metrics.json").read_text())
    assert metrics["variant"] == "fixed_antenna" and set(METRIC_COLUMNS) <= set(metrics)
    assert main(["train"]) == 2
    assert main(["train", "--resume", str(tmp_path / "nothing")]) == 2
    assert main(["train", "--algo", "sac", "--out", str(tmp_path / "bad"), "--hp", "top_k=2"]) == 2
    err = capsys.readouterr().err
    assert "hp.top_k: unknown hyperparameter" in err and not (tmp_path / "bad").exists()
