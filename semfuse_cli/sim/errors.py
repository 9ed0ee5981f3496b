"""Errors of the simulator."""

from semfuse_cli.errors import ConfigError, SemfuseError


class SimError(SemfuseError):
    """The simulation could not be run or its outputs could not be written."""


class SimConfigError(SimError, ConfigError):
    """A simulator setting is missing, of the wrong type or out of range (names the key)."""
