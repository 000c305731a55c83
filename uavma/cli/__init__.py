"""The ``uavma`` command line.  Each sub-command lives in its own module of this package.

Errors in user input (a bad config key or value, a missing run folder, ...) are printed as one
line on stderr, ``uavma: error: ...``, with exit code 2 and no traceback; Ctrl-C exits with 130.
"""

from __future__ import annotations

import sys

import click

from uavma.errors import ConfigError

__all__ = ["cli", "main", "UserError"]


class UserError(click.ClickException):
    """Bad input from the user: reported in one line, exit code 2."""

    exit_code = 2


@click.group(context_settings={"help_option_names": ["-h", "--help"], "max_content_width": 100})
@click.version_option(package_name="uavma")
def cli() -> None:
    """uavma: UAV-carried movable antennas for joint wireless power transfer and covert communications."""
    from uavma._procs import one_blas_thread

    one_blas_thread()  # results do not depend on the machine's cores (uavma._procs)


def _register() -> None:
    from uavma.cli import (
        animate,
        bench,
        evaluate,
        export,
        generalize,
        imitate,
        info,
        plan,
        plot,
        reproduce,
        sweep,
        train,
    )

    for module in (train, evaluate, reproduce, generalize, imitate, plot, export, animate, plan, sweep, bench, info):
        for command in module.COMMANDS:
            cli.add_command(command)


_register()


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``uavma`` console script; returns the exit code."""
    try:
        rv = cli.main(args=argv, prog_name="uavma", standalone_mode=False)
        return rv if isinstance(rv, int) else 0
    except (ConfigError, UserError) as exc:
        message = exc.message if isinstance(exc, click.ClickException) else str(exc)
        click.echo(f"uavma: error: {message}", err=True)
        return 2
    except click.exceptions.Abort:
        click.echo("uavma: interrupted", err=True)
        return 130
    except OSError as exc:  # e.g. a write that failed (no space left): the files written before it stay intact
        where = f"{exc.filename}: " if exc.filename else ""
        click.echo(f"uavma: error: {where}{exc.strerror or exc}", err=True)
        return 1
    except click.ClickException as exc:  # usage errors from click itself
        click.echo(f"uavma: error: {exc.format_message()} (see 'uavma --help')", err=True)
        return exc.exit_code
    except KeyboardInterrupt:
        click.echo("uavma: interrupted", err=True)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
