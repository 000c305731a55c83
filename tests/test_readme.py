"""The README's architecture table names every module of the package and nothing that does not exist."""

from __future__ import annotations

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _table_modules() -> set[str]:
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    table = text.split("## Architecture", 1)[1].split("\n## ", 1)[0]
    names: set[str] = set()
    for cell in re.findall(r"`(uavma(?:\.[\w{},]+)+)`", table):
        head, _, group = cell.partition("{")
        names |= {head + part for part in group.rstrip("}").split(",")} if group else {cell}
    return names


def _package_modules() -> set[str]:
    out = set()
    for path in (ROOT / "uavma").rglob("*.py"):
        parts = path.relative_to(ROOT).with_suffix("").parts
        if parts[-1] not in ("__init__", "__main__"):  # packages are named through their modules
            out.add(".".join(parts))
    return out


def test_architecture_table_matches_the_package() -> None:
    listed, present = _table_modules(), _package_modules()
    assert not present - listed, f"modules missing from the README's architecture table: {sorted(present - listed)}"
    assert not listed - present, (
        f"the README's architecture table names modules that do not exist: {sorted(listed - present)}"
    )
