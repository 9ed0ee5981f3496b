"""semfuse: offline multi-modal semantic fusion for UAV and robot flight logs.

The stages (``logs``, ``geometry``, ``sync``, ``models``, ``fusion``, ``mapping``,
``evaluation``, ``export``, ``sim``, ``taxonomy``) are independent packages with small typed
interfaces; :mod:`semfuse_cli.pipeline` composes them and :mod:`semfuse_cli.cli` only parses
arguments.
"""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("semfuse")
except PackageNotFoundError:  # running from a source tree without an install
    __version__ = "0.0.0+unknown"

__all__ = ["__version__"]
