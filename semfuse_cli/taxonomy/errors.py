"""Errors of the taxonomy package."""

from semfuse_cli.errors import SemfuseError


class TaxonomyError(SemfuseError):
    """The taxonomy or a label map file is missing, malformed or inconsistent, or a class,
    label map or source class name looked up in it does not exist."""
