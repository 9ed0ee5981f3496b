"""Decoder look-up: an explicit table of built-ins, plus ``package.module:function`` entries
imported with :mod:`importlib` for user decoders."""

from __future__ import annotations

import importlib
from collections.abc import Mapping
from pathlib import Path
from types import MappingProxyType

from semfuse_cli.models import _detection_decoders as det
from semfuse_cli.models import _segmentation_decoders as seg
from semfuse_cli.models.decoding import Decoder
from semfuse_cli.models.errors import DecoderError

#: Built-in decoders by name, and the roles each one serves.
BUILTIN_DECODERS: Mapping[str, Decoder] = MappingProxyType(
    {
        "segmentation_logits": seg.segmentation_logits,
        "segmentation_probabilities": seg.segmentation_probabilities,
        "segmentation_labels": seg.segmentation_labels,
        "ssd_tf": det.ssd_tf,
        "torchvision": det.torchvision,
        "yolov5": det.yolov5,
        "yolov8": det.yolov8,
        "yolox": det.yolox,
        "nanodet": det.nanodet,
    }
)

DECODER_ROLES: Mapping[str, tuple[str, ...]] = MappingProxyType(
    {
        "segmentation_logits": ("image_segmentation", "lidar_segmentation"),
        "segmentation_probabilities": ("image_segmentation", "lidar_segmentation"),
        "segmentation_labels": ("image_segmentation", "lidar_segmentation"),
        "ssd_tf": ("detection",),
        "torchvision": ("detection",),
        "yolov5": ("detection",),
        "yolov8": ("detection",),
        "yolox": ("detection",),
        "nanodet": ("detection",),
    }
)


def is_user_decoder(name: str) -> bool:
    """True for ``package.module:function`` names."""
    return ":" in name


def resolve_decoder(name: str, role: str, manifest_path: Path) -> Decoder:
    """The decoder function a manifest names.

    Raises:
        DecoderError: an unknown built-in, a built-in for another role, or a user entry
            whose module cannot be imported or has no such callable.
    """
    where = f"{manifest_path}: key 'decoder'"
    if not is_user_decoder(name):
        if name not in BUILTIN_DECODERS:
            raise DecoderError(
                f"{where}: '{name}' is not a built-in decoder; the built-ins are "
                f"{', '.join(BUILTIN_DECODERS)}. A decoder of your own is named as "
                "'package.module:function' (see docs/models.md, 'User decoders')."
            )
        if role not in DECODER_ROLES[name]:
            fitting = [n for n, roles in DECODER_ROLES.items() if role in roles]
            raise DecoderError(
                f"{where}: '{name}' decodes {' or '.join(DECODER_ROLES[name])} outputs, but the "
                f"model's role is {role}; use one of {', '.join(fitting)}."
            )
        return BUILTIN_DECODERS[name]
    module_name, _, attr = name.partition(":")
    if not module_name or not attr:
        raise DecoderError(f"{where}: '{name}' must look like 'package.module:function'.")
    try:
        module = importlib.import_module(module_name)
    except ModuleNotFoundError as err:
        raise DecoderError(
            f"{where}: cannot import module '{module_name}' of decoder '{name}': {err}. Install "
            "the package that provides it, or put its folder on PYTHONPATH."
        ) from err
    except (Exception, SystemExit) as err:  # the module's own code runs: anything may happen
        raise DecoderError(
            f"{where}: importing module '{module_name}' of decoder '{name}' failed: "
            f"{describe_failure(err)}. Fix the module (python -c 'import {module_name}' "
            "shows the traceback)."
        ) from err
    try:
        func = getattr(module, attr, None)
    except (Exception, SystemExit) as err:
        raise DecoderError(
            f"{where}: looking up '{attr}' in module '{module_name}' failed: "
            f"{describe_failure(err)}."
        ) from err
    if func is None or not callable(func):
        public = sorted(
            n for n in dir(module) if not n.startswith("_") and callable(getattr(module, n))
        )
        raise DecoderError(
            f"{where}: module '{module_name}' has no callable '{attr}'; its callables are "
            f"{', '.join(public) or '(none)'}."
        )
    decoder: Decoder = func
    return decoder


def describe_failure(err: BaseException) -> str:
    """One line for what a user decoder's module or function raised."""
    if isinstance(err, SystemExit):
        return f"it called sys.exit({err.code!r})"
    if isinstance(err, SyntaxError):
        return f"SyntaxError: {err.msg} ({err.filename}, line {err.lineno})"
    text = " ".join(str(err).split())
    return f"{type(err).__name__}: {text}" if text else type(err).__name__
