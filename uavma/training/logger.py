"""The one logger of every agent: the per-episode CSV (SPEC §8) and the progress bar.

Columns of ``progress.csv``, in order: ``episode`` (0-based), the SPEC §8 metrics
(:data:`uavma.env.rollout.METRIC_COLUMNS`), ``wall_s`` (seconds of training since the run started,
summed over resumed sessions), then ``steps`` (environment steps so far), ``updates`` (gradient
steps so far), ``episode_steps``, then the agent's own averages over the episode's updates (e.g.
``critic_loss``, ``alpha``; ``expert_usage_0..O-1`` for MoE-SAC).  Environments without
``info["episode_metrics"]`` (e.g. Pendulum) fill only ``reward``; the other metric cells are empty.

Rows are kept in memory (they are also stored in every checkpoint) and appended to the file as
they come; on resume the file is rewritten atomically from the checkpoint's rows, so it never
holds an episode that the checkpoint does not know.
"""

from __future__ import annotations

import csv
import io
import math
import time
from collections import deque
from pathlib import Path
from typing import Any, Sequence

from uavma._io import atomic_write_text
from uavma.env.rollout import METRIC_COLUMNS

__all__ = ["LOOP_COLUMNS", "EpisodeLogger"]

LOOP_COLUMNS = ("episode", *METRIC_COLUMNS, "wall_s", "steps", "updates", "episode_steps")


def _cell(value: Any) -> str:
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return ""
    if isinstance(value, float):
        return repr(value)  # shortest exact round-trip: two runs compare bit for bit
    return str(value)


class EpisodeLogger:
    """Writes ``progress.csv`` and drives the tqdm bar (episode, ETA, recent reward, arrival ratio)."""

    def __init__(self, path: Path, columns: Sequence[str], rows: list[list[Any]], total: int, desc: str, progress: bool,
                 window: int = 20) -> None:
        self.path, self.columns, self.rows = path, tuple(columns), rows
        buf = io.StringIO()
        writer = csv.writer(buf, lineterminator="\n")
        writer.writerow(self.columns)
        for row in rows:
            writer.writerow([_cell(v) for v in row])
        atomic_write_text(path, buf.getvalue())
        self._file = open(path, "a", encoding="utf-8", newline="")
        self._writer = csv.writer(self._file, lineterminator="\n")
        self._recent_reward: deque[float] = deque(maxlen=window)
        self._recent_reached: deque[float] = deque(maxlen=window)
        i_reward, i_reached = self.columns.index("reward"), self.columns.index("reached")
        for row in rows[-window:]:
            self._recent_reward.append(row[i_reward])
            if row[i_reached] is not None:
                self._recent_reached.append(row[i_reached])
        self._bar = None
        if progress:
            from tqdm.auto import tqdm

            self._bar = tqdm(total=total, initial=len(rows), desc=desc, unit="ep", dynamic_ncols=True, mininterval=0.5)
        self._t0, self._steps0 = time.perf_counter(), None

    def log(self, row: dict[str, Any]) -> None:
        values = [row.get(c) for c in self.columns]
        self.rows.append(values)
        self._writer.writerow([_cell(v) for v in values])
        self._file.flush()
        self._recent_reward.append(row["reward"])
        if row.get("reached") is not None:
            self._recent_reached.append(row["reached"])
        if self._bar is not None:
            if self._steps0 is None:
                self._steps0, self._t0 = row["steps"] - row["episode_steps"], self._t0
            elapsed = time.perf_counter() - self._t0
            postfix = {"reward": f"{sum(self._recent_reward) / len(self._recent_reward):.3g}"}
            if self._recent_reached:
                postfix["arrival"] = f"{sum(self._recent_reached) / len(self._recent_reached):.2f}"
            postfix["steps/s"] = f"{(row['steps'] - self._steps0) / max(elapsed, 1e-9):.0f}"
            self._bar.set_postfix(postfix, refresh=False)
            self._bar.update(1)

    def close(self) -> None:
        if self._bar is not None:
            self._bar.close()
        self._file.close()
