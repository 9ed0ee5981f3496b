"""The root of semfuse's exception tree.

Every error the library raises on purpose derives from :class:`SemfuseError`. Each package
defines its own small subclasses (``logs.errors``, ``geometry.errors``, ...). Messages are
complete sentences that say what was wrong, what was available and what to do; only the CLI
turns them into exit codes.
"""


class SemfuseError(Exception):
    """Base class of every error semfuse raises on purpose."""


class ConfigError(SemfuseError):
    """A configuration value is missing, of the wrong type or out of range."""
