"""``uavma plot``: redraw figures (and, for a reproduction, its tables and report) from saved runs."""

from __future__ import annotations

from pathlib import Path

import click

__all__ = ["COMMANDS"]


@click.command()
@click.argument("run_dirs", nargs=-1, required=True, type=click.Path(exists=True, file_okay=False, path_type=Path))
@click.option("--out", type=click.Path(file_okay=False, path_type=Path), default=None,
              help="Where to write the figures (default: DIR/figures for one reproduction folder, else ./figures).")
@click.option("--beam-map-slots", default=None, metavar="T1,T2,...",
              help="Instead: the beam-map figure of these slots (0-based) of one mission folder (a plan, a run, an "
              "evaluation).")
def plot(run_dirs: tuple[Path, ...], out: Path | None, beam_map_slots: str | None) -> None:
    """Redraw the figures from RUN_DIRS: reproduction folders or single training/planner runs. No retraining."""
    from uavma.cli import UserError

    if beam_map_slots is not None:
        from uavma.reporting.maps import plot_beam_map

        if len(run_dirs) != 1:
            raise UserError("--beam-map-slots: give exactly one mission folder")
        try:
            slots = [int(t) for t in beam_map_slots.split(",") if t.strip()]
        except ValueError:
            raise UserError(f"--beam-map-slots: expected integers like 0,10,20, got {beam_map_slots!r}") from None
        for path in plot_beam_map(run_dirs[0], slots, out or Path("figures")):
            click.echo(str(path))
        return
    from uavma.model.config import Config
    from uavma.reporting.plots import plot_all
    from uavma.reporting.report import write_outputs
    from uavma.reporting.results import collect

    first = run_dirs[0]
    config_file = first / "config.yaml"
    config = Config.from_file(config_file) if config_file.exists() else Config()
    if len(run_dirs) == 1 and (first / "runs").is_dir() and out is None:
        written = write_outputs(first, config)
        click.echo(f"redrew figures, tables and report in {first}")
        for p in written.values():
            click.echo(f"  {p}")
        return
    try:
        groups = collect(run_dirs)
    except FileNotFoundError as exc:
        raise UserError(str(exc)) from None
    if not groups:
        raise UserError("no runs found in " + ", ".join(map(str, run_dirs)))
    for path in plot_all(groups, out or Path("figures"), config):
        click.echo(str(path))


COMMANDS = [plot]
