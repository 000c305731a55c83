"""The one CSV writer and the one Markdown-table writer of the experiments (reproduction,
generalization, sweeps): atomic, so a reader never sees half a table."""

from __future__ import annotations

import csv
import io
import math
from pathlib import Path
from typing import Any

from uavma._io import atomic_write_text

__all__ = ["write_csv", "markdown_table"]


def write_csv(path: Path, rows: list[dict[str, Any]]) -> None:
    """``rows`` (dicts with the same keys, in column order) as a CSV file with a header, written
    atomically; an empty list writes an empty file."""
    buf = io.StringIO()
    if rows:
        writer = csv.DictWriter(buf, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    atomic_write_text(path, buf.getvalue())


def markdown_table(rows: list[dict[str, Any]], columns: list[tuple[str, str, str]]) -> str:
    """A Markdown table of ``rows``; ``columns`` are ``(key, title, format spec)`` (spec ``""``:
    ``str``; a non-finite float prints as ``–``)."""
    lines = ["| " + " | ".join(title for _, title, _ in columns) + " |", "|" + "---|" * len(columns)]
    for r in rows:
        cells = []
        for key, _, fmt in columns:
            v = r[key]
            cells.append(("–" if isinstance(v, float) and not math.isfinite(v) else format(v, fmt)) if fmt else str(v))
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"
