"""Errors of the adaptation package (``semfuse adapt``). Each message says what to do."""

from __future__ import annotations

from semfuse_cli.errors import SemfuseError

#: How to install the training extra; every message about a missing torch names it.
TRAIN_EXTRA = "pip install 'semfuse[train]'"


class AdaptationError(SemfuseError):
    """Runs that cannot be adapted on (no camera FoV points, another LiDAR, an incomplete
    run, clouds that do not match their scans), a bad option or an unusable base model."""


class TorchMissingError(AdaptationError):
    """``semfuse adapt`` needs torch, the optional ``train`` extra."""

    def __init__(self) -> None:
        super().__init__(
            f"semfuse adapt trains a network and needs torch, which is not installed: {TRAIN_EXTRA}"
        )


def require_torch() -> None:
    """Raise :class:`TorchMissingError` unless torch can be imported."""
    try:
        import torch  # noqa: F401
    except ImportError as err:
        raise TorchMissingError() from err
