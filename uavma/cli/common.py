"""Options and helpers shared by the sub-commands."""

from __future__ import annotations

from pathlib import Path
from typing import Any, Callable, Sequence

import click

from uavma.layers.projection import VARIANTS
from uavma.model.config import Config, parse_assignments

__all__ = ["config_option", "set_option", "variant_option", "with_backend", "experiment_options", "load_config",
           "print_metrics"]

config_option = click.option(
    "--config", "config_path", type=click.Path(dir_okay=False, path_type=Path), default=None,
    help="YAML or TOML scenario file over the paper preset (SPEC §4).",
)
set_option = click.option(
    "--set", "overrides", multiple=True, metavar="KEY=VALUE",
    help="Override one config key, e.g. --set radio.covertness=0.05 (repeatable; VALUE is YAML).",
)
backend_options = [click.option("--backend", type=click.Choice(["local", "ray"]), default="local", show_default=True,
                                help="Run the jobs (or a table's chunks) in local processes or as Ray tasks "
                                "(the [ray] extra)."),
                   click.option("--address", default=None,
                                help="Ray cluster address (default: start a local Ray instance); an experiment's jobs "
                                "need the output folder on every node, a table's chunks do not (docs/cluster.md)."),]


def _stacked(options: Sequence[Callable[[Any], Any]]) -> Callable[[Any], Any]:
    """One decorator that adds ``options`` to a command, in that order in its help."""
    def decorate(command: Any) -> Any:
        for option in reversed(options):
            command = option(command)
        return command

    return decorate


#: Add ``--backend`` and ``--address`` to a command.
with_backend = _stacked(backend_options)


def experiment_options(*, quick: str, full: str, seeds: str, episodes: str, jobs: str, out: str,
                       own: Sequence[Callable[[Any], Any]] = ()) -> Callable[[Any], Any]:
    """The options of the experiment commands (``uavma reproduce``, ``uavma generalize``): ``--quick``
    (the default) / ``--full``, ``--seeds``, ``--episodes``, the command's ``own`` options, ``--jobs``,
    ``--backend`` / ``--address``, ``--config``, ``--set`` and ``--out``, with the help texts that
    differ between the commands."""
    return _stacked([
        click.option("--quick", "mode", flag_value="quick", default=True, help=quick),
        click.option("--full", "mode", flag_value="full", help=full),
        click.option("--seeds", type=click.IntRange(min=1), default=None, help=seeds),
        click.option("--episodes", type=click.IntRange(min=1), default=None, help=episodes),
        *own,
        click.option("--jobs", type=click.IntRange(min=1), default=None, help=jobs),
        *backend_options,
        config_option,
        set_option,
        click.option("--out", type=click.Path(file_okay=False, path_type=Path), required=True, help=out),
    ])


variant_option = click.option(
    "--variant", type=click.Choice(VARIANTS), default="full", show_default=True,
    help="full, fixed_antenna (FAP) or fixed_trajectory (FT).",
)


def parse_overrides(overrides: Sequence[str]) -> dict[str, Any]:
    """``--set KEY=VALUE`` items -> ``{dotted key: value}`` (VALUE is YAML)."""
    return parse_assignments(overrides, "--set")


def load_config(config_path: Path | None, overrides: tuple[str, ...] | list[str] = ()) -> Config:
    """The preset, overlaid with ``config_path`` and then with the ``--set`` overrides."""
    config = Config.from_file(config_path) if config_path is not None else Config()
    return config.with_overrides(parse_overrides(overrides)) if overrides else config


def print_metrics(metrics: dict[str, Any]) -> None:
    width = max(len(k) for k in metrics)
    for key, value in metrics.items():
        text = f"{value:.6g}" if isinstance(value, float) else str(value)
        click.echo(f"{key:<{width}}  {text}")


def parse_methods(text: str) -> tuple[str, ...]:
    """``--methods M,...`` as the methods' names (SPEC's spelling, case-insensitive); an unknown
    name is a UserError that lists the allowed ones."""
    from uavma.cli import UserError
    from uavma.reporting.methods import METHODS, method_by_name

    try:
        return tuple(method_by_name(m.strip()).name for m in text.split(",") if m.strip())
    except KeyError as exc:
        allowed = ", ".join(m.name for m in METHODS)
        raise UserError(f"--methods: unknown method {exc.args[0]!r}; allowed: {allowed}") from None
