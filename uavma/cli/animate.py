"""``uavma animate``: a GIF of one mission, slot by slot."""

from __future__ import annotations

from pathlib import Path

import click

__all__ = ["COMMANDS"]


@click.command()
@click.argument("mission", type=click.Path(exists=True, file_okay=False, path_type=Path))
@click.option("--out", type=click.Path(dir_okay=False, path_type=Path), required=True, help="The GIF to write.")
@click.option("--fps", type=click.IntRange(min=1, max=30), default=4, show_default=True,
              help="Slots per second of the animation.")
def animate(mission: Path, out: Path, fps: int) -> None:
    """Draw MISSION (a planner folder, a training run, or an evaluation folder with plan.npz) slot by
    slot: the UAV on its path over the ground maps of the energy and covert beams' received power
    (the nulls at the Warden and at the covert user show as dark spots), the antenna positions and
    per-slot covert / energy / rate readouts."""
    from uavma.reporting.maps import animate as run

    if out.suffix.lower() != ".gif":
        from uavma.cli import UserError

        raise UserError(f"--out: must end in .gif, got {str(out)!r}")
    click.echo(f"wrote {run(mission, out, fps=fps)}")


COMMANDS = [animate]
