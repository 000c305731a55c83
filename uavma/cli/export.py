"""``uavma export``: copy an experiment folder's small artefacts (tables, report, figures, every
finished run's log and evaluation) to commit or share them, without checkpoints."""

from __future__ import annotations

from pathlib import Path

import click

__all__ = ["COMMANDS"]


@click.command("export")
@click.argument("src", type=click.Path(exists=True, file_okay=False, path_type=Path))
@click.argument("dest", type=click.Path(file_okay=False, path_type=Path))
def export(src: Path, dest: Path) -> None:
    """Copy SRC's tables, report, figures (PNG) and finished runs (logs, evaluations, plans) into DEST.

    `uavma plot DEST` redraws everything from the copy; copied back, a re-run of the command that
    made SRC reuses the exported runs and trains only the unfinished ones."""
    from uavma.cli import UserError
    from uavma.experiments.export import export_results

    try:
        written = export_results(src, dest)
    except ValueError as exc:
        raise UserError(str(exc)) from None
    runs = sum(1 for p in written if p.name == "metrics.json")
    click.echo(f"exported {len(written)} files ({runs} finished evaluations and plans) to {dest}")


COMMANDS = [export]
