"""Errors of the ``models`` package.

Every message names what was wrong (the manifest file and key where there is one), what was
available and what to do.
"""

from __future__ import annotations

from pathlib import Path

from semfuse_cli.errors import SemfuseError


class ModelError(SemfuseError):
    """A model, its manifest or its runtime cannot be used as asked."""


class ManifestError(ModelError):
    """A model manifest is invalid; the message names the file and the key."""

    def __init__(self, path: Path | str, key: str, problem: str) -> None:
        self.path = Path(path)
        self.key = key
        self.problem = problem
        where = f"{self.path}: key '{key}'" if key else f"{self.path}"
        super().__init__(f"{where}: {problem}")


class ProviderError(ModelError):
    """An execution provider was asked for but is not installed in onnxruntime."""


class DecoderError(ModelError):
    """A decoder cannot be found, or its output does not fit the model's role."""


class InferenceError(ModelError):
    """onnxruntime failed to load or run a model, or an input does not fit the model."""
