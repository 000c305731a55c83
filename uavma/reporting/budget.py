"""An experiment's budget (seeds, episodes, the Planner's restarts) and the measured wall time of
its sessions, as its record keeps them and its report states them."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

from uavma.errors import ConfigError

__all__ = ["Budget", "sessions_wall_time"]


def sessions_wall_time(record: dict[str, Any]) -> str:
    """The measured wall time of a resumable command's folder, for its report: the total, and each
    session's when there were several (a folder completed by re-running part of it holds more than
    one reproduction's sessions, so the total alone would read as the time of one)."""
    minutes = [s.get("wall_s", 0.0) / 60 for s in record.get("sessions", [])]
    text = f"{sum(minutes):.1f} min over {len(minutes)} session(s)"
    return text + f" ({' + '.join(f'{m:.1f}' for m in minutes)} min)" if len(minutes) > 1 else text


@dataclass(frozen=True)
class Budget:
    """An experiment's budget (reproduce, generalize).  ``None``: the default of what it feeds (the
    Planner's restarts and iterations); ``layouts`` is the generalization's."""

    mode: str
    seeds: int
    episodes: int
    planner_restarts: int | None = None
    planner_iterations: int | None = None
    layouts: int | None = None
    planner_grid: float | None = None  # m, the global Planner's grid (None: its default)
    imitation_layouts: int | None = None  # training layouts of the learners from the optimum (generalize)
    slot_model_steps: int | None = None  # the slot model's gradient steps (generalize; None: SlotModelHP's)
    program_grid: float | None = None  # m, Learned g + DP's program at decision time (generalize; None: the model's)

    def given(self, **values: float | None) -> "Budget":
        """This (a mode's) budget with every given value in place of its own; ``None``: keep it.
        A given value must be an integer >= 1, the grid a number > 0 (the error names the command's option)."""
        for key, value in values.items():
            if value is None:
                continue
            if key in ("planner_grid", "program_grid"):
                if isinstance(value, bool) or not isinstance(value, (int, float)) or not value > 0:
                    raise ConfigError(f"--{key.replace('_', '-')}: must be > 0 m, got {value!r}")
            elif not isinstance(value, int) or isinstance(value, bool) or value < 1:
                raise ConfigError(f"--{key.replace('_', '-')}: must be >= 1, got {value!r}")
        return dataclasses.replace(self, **{k: v for k, v in values.items() if v is not None})
