"""``uavma config``: print the resolved configuration and the spaces it implies."""

from __future__ import annotations

from pathlib import Path

import click

from uavma.cli.common import config_option, load_config, set_option

__all__ = ["COMMANDS"]


@click.command("config")
@config_option
@set_option
def show_config(config_path: Path | None, overrides: tuple[str, ...]) -> None:
    """Print the resolved configuration (YAML) after validation, with the MDP's dimensions."""
    from uavma.env.mission import MissionModel
    from uavma.layers.projection import VARIANTS
    from uavma.model.physics import max_covert_ratio

    config = load_config(config_path, overrides)
    click.echo(config.to_yaml().rstrip())
    models = [MissionModel.from_config(config, v) for v in VARIANTS]  # the environments' own spaces
    dims = ", ".join(f"{m.variant} {m.action_dim}" for m in models)
    click.echo(f"# observation dim {models[0].observation_dim}; action dim under action.layer: {config.action.layer}: "
               f"{dims}")
    click.echo(f"# covert when rho <= {max_covert_ratio(config.radio.covertness):.4f} (xi* >= "
               f"{1 - config.radio.covertness:g})")


COMMANDS = [show_config]
