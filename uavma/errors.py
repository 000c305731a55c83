"""The error types users see.  Each message names the offending key, argument or folder and what
is allowed; the CLI prints it in one line with exit code 2."""

from __future__ import annotations

__all__ = ["ConfigError", "RunError"]


class ConfigError(ValueError):
    """An invalid configuration or argument; the message names the key and the allowed range."""


class RunError(ConfigError):
    """An unusable run directory, or arguments that contradict the run stored in it."""
