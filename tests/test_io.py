"""Atomic writes: the whole file or nothing, with the permissions a plain open() would give."""

from __future__ import annotations

import os
import stat
from pathlib import Path

import pytest

from uavma._io import atomic_path, atomic_write_text


def test_atomic_write_has_the_permissions_of_a_plain_write(tmp_path: Path) -> None:
    (tmp_path / "plain.txt").write_text("x")
    atomic_write_text(tmp_path / "atomic.txt", "x")
    mode = lambda p: stat.S_IMODE(os.stat(p).st_mode)  # noqa: E731
    assert mode(tmp_path / "atomic.txt") == mode(tmp_path / "plain.txt")


def test_failed_write_leaves_the_old_file_and_no_temporary(tmp_path: Path) -> None:
    target = tmp_path / "result.csv"
    target.write_text("old")
    with pytest.raises(RuntimeError), atomic_path(target) as tmp:
        tmp.write_text("half")
        raise RuntimeError("interrupted")
    assert target.read_text() == "old"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["result.csv"]


def test_session_clock_counts_every_session_and_survives_a_kill(tmp_path: Path,
                                                                monkeypatch: pytest.MonkeyPatch) -> None:
    import json

    from uavma.experiments import jobs

    now = [100.0]
    monkeypatch.setattr(jobs.time, "perf_counter", lambda: now[0])
    path = tmp_path / "run.json"
    first = jobs.SessionClock({"budget": 1}, path)
    assert json.loads(path.read_text())["sessions"] == [{"started": first.record["sessions"][0]["started"]}]
    now[0] += 30.0
    first.refresh()  # less than a minute since the last write: nothing written
    assert "wall_s" not in json.loads(path.read_text())["sessions"][0]
    now[0] += 45.0
    first.refresh()  # a session killed after this point still counts 75 s
    assert json.loads(path.read_text())["sessions"][0]["wall_s"] == pytest.approx(75.0)
    second = jobs.SessionClock(json.loads(path.read_text()), path)  # resumed in a new session
    now[0] += 10.0
    second.refresh(final=True)
    sessions = json.loads(path.read_text())["sessions"]
    assert [s["wall_s"] for s in sessions] == pytest.approx([75.0, 10.0])


def test_sessions_wall_time_gives_the_total_and_each_session() -> None:
    from uavma.reporting.budget import sessions_wall_time

    # the last session was killed before its first write: it counts 0 s
    record = {"sessions": [{"started": "a", "wall_s": 90.0}, {"started": "b", "wall_s": 30.0}, {"started": "c"}]}
    assert sessions_wall_time(record) == "2.0 min over 3 session(s) (1.5 + 0.5 + 0.0 min)"
    assert sessions_wall_time({"sessions": [{"wall_s": 90.0}]}) == "1.5 min over 1 session(s)"
