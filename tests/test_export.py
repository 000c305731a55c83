"""``uavma export``: small artefacts only, finished runs only, and an export that redraws and resumes."""

from __future__ import annotations

import csv
import shutil
from pathlib import Path

import pytest

from uavma.cli import main
from uavma.experiments.export import export_results
from uavma.experiments.reproduce import reproduce

ARGS = dict(mode="quick", episodes=2, seeds=1, jobs=1, methods=("Random", "SAC"), layers=("paper",), progress=False)


def _rows(path: Path) -> dict[str, dict[str, str]]:
    with path.open() as fh:
        return {r["method"]: r for r in csv.DictReader(fh)}


@pytest.mark.slow
def test_export_keeps_the_small_files_of_finished_runs_and_resumes(tmp_path: Path) -> None:
    out = reproduce(tmp_path / "rep", **ARGS)
    assert list(out.rglob("*.pt")), "the reproduction wrote no checkpoint: nothing would be left out"
    written = export_results(out, tmp_path / "exp")
    exp = tmp_path / "exp"
    # the export's own lock (git ignores it)
    files = {p.relative_to(exp) for p in exp.rglob("*") if p.is_file() and p.name != ".lock"}
    assert files == set(written)
    assert not [p for p in files if p.suffix in (".pt", ".pdf") or "checkpoints" in p.parts or p.name.startswith(".")]
    sac = Path("runs/paper/sac/seed0")
    for name in ("run.json", "progress.csv", "config.yaml", "eval/metrics.json", "eval/trajectory.csv",
                 "eval/plan.npz"):
        assert sac / name in files, name
    assert {Path("results.csv"), Path("report.md"), Path("reproduce.json"), Path("figures/training_paper.png")} <= files

    # the export alone redraws the same table
    original = (out / "results.csv").read_text()
    (exp / "results.csv").unlink()
    assert main(["plot", str(exp)]) == 0
    assert (exp / "results.csv").read_text() == original

    # a run without its final evaluation is unfinished: left out, and trained again on resume
    (out / sac / "eval" / "metrics.json").unlink()
    export_results(out, tmp_path / "exp2")
    assert not (tmp_path / "exp2" / sac).exists()
    assert (tmp_path / "exp2" / "runs/paper/random/seed0/eval/metrics.json").exists()
    resumed = tmp_path / "resumed"
    shutil.copytree(tmp_path / "exp2", resumed)
    kept = (resumed / "runs/paper/random/seed0/progress.csv").stat().st_mtime_ns
    reproduce(resumed, **ARGS)
    assert (resumed / "runs/paper/random/seed0/progress.csv").stat().st_mtime_ns == kept  # reused
    assert (resumed / sac / "eval" / "metrics.json").exists()  # trained and evaluated again
    before, after = _rows(out / "results.csv"), _rows(resumed / "results.csv")
    for method in ("Random", "SAC"):  # same seed, one thread: the same episodes
        assert after[method]["reward_mean"] == before[method]["reward_mean"], method


def test_export_refuses_a_destination_inside_the_source(tmp_path: Path) -> None:
    (tmp_path / "src").mkdir()
    with pytest.raises(ValueError, match="dest"):
        export_results(tmp_path / "src", tmp_path / "src" / "copy")
    assert main(["export", str(tmp_path / "src"), str(tmp_path / "src" / "copy")]) == 2
    assert main(["export", str(tmp_path / "missing"), str(tmp_path / "x")]) == 2
