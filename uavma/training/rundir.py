"""The run directory written by :func:`uavma.training.train`, its metadata and its checkpoints.

Layout::

    DIR/config.yaml           resolved scenario config (Config.save)
    DIR/run.json              algo, variant, env_id, seed, episodes (requested), episodes_done,
                              hyperparameters, threads, status "running"/"finished", wall_s, ...
    DIR/progress.csv          one row per finished episode (columns: uavma.training.logger)
    DIR/evaluations.csv       the deterministic policy's episode every ``eval_every`` episodes
                              (uavma.training.loop.EVAL_COLUMNS; CovertWPT runs of learning agents)
    DIR/checkpoints/last.pt   everything needed to continue (written atomically)
    DIR/policy.pt             the final actor (written when the run finishes)

Checkpoints and policies are ``torch.save`` files of tensors and plain Python values only, and
are read back with ``torch.load(weights_only=True)``: loading one never runs pickled code.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import torch

from uavma._io import atomic_path, atomic_write_json
from uavma.errors import RunError

__all__ = ["RunError", "RunDir", "read_checkpoint", "run_status"]

CHECKPOINT_FORMAT = "uavma-checkpoint-1"
POLICY_FORMAT = "uavma-policy-1"


class RunDir:
    """Paths and file formats of one run directory."""

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        self.config = self.path / "config.yaml"
        self.meta = self.path / "run.json"
        self.progress = self.path / "progress.csv"
        self.evaluations = self.path / "evaluations.csv"
        self.checkpoint = self.path / "checkpoints" / "last.pt"
        self.policy = self.path / "policy.pt"

    def read_meta(self) -> dict[str, Any]:
        try:
            return json.loads(self.meta.read_text(encoding="utf-8"))
        except FileNotFoundError:
            raise RunError(
                f"run directory {str(self.path)!r}: no run.json (not a training run, or never started)"
            ) from None
        except (OSError, json.JSONDecodeError) as exc:
            raise RunError(f"run directory {str(self.path)!r}: cannot read run.json ({exc})") from None

    def write_meta(self, meta: dict[str, Any]) -> None:
        atomic_write_json(self.meta, meta)

    def save(self, path: Path, obj: dict[str, Any]) -> None:
        """``torch.save`` to a temporary file beside ``path``, then rename: never half-written."""
        with atomic_path(path) as tmp:
            torch.save(obj, tmp)

    def load(self, path: Path, expected_format: str) -> dict[str, Any]:
        obj = read_checkpoint(path)
        if not isinstance(obj, dict) or obj.get("format") != expected_format:
            raise RunError(f"{path}: not a {expected_format} file")
        return obj


def read_checkpoint(path: str | Path) -> Any:
    """A ``torch.save`` file of tensors and plain Python values, read with ``weights_only=True`` (a file
    holding any other pickled object is refused: reading one never runs its code), else a one-line
    :class:`RunError` naming the file."""
    try:
        return torch.load(path, map_location="cpu", weights_only=True)
    except FileNotFoundError:
        raise RunError(f"{path}: not found") from None
    except Exception as exc:  # a truncated, foreign or pickled-code file: say which one, in one line
        # torch's own message is advice about weights_only, not about the file: only its first sentence
        first = (str(exc).strip().splitlines() or [""])[0].split(". ")[0].rstrip(".")
        raise RunError(f"{path}: not a readable uavma checkpoint, corrupt or not written by uavma "
                       f"({type(exc).__name__}: {first})") from None


def run_status(run_dir: str | Path) -> str:
    """``"missing"`` (no run.json), ``"running"`` (started, unfinished or interrupted) or ``"finished"``."""
    meta_path = RunDir(run_dir).meta
    if not meta_path.exists():
        return "missing"
    status = RunDir(run_dir).read_meta().get("status")
    return "finished" if status == "finished" else "running"
