"""Decoder look-up: an explicit table of built-ins, plus user decoders: ``package.module:
function`` entries imported with :mod:`importlib`, or ``./file.py:function`` files named
relative to the manifest."""

from __future__ import annotations

import hashlib
import importlib
import importlib.util
import sys
from collections.abc import Mapping
from pathlib import Path
from types import MappingProxyType, ModuleType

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
        raise DecoderError(
            f"{where}: '{name}' must look like 'package.module:function' or "
            "'./file.py:function' (a file relative to the manifest)."
        )
    if module_name.endswith(".py"):
        module = _module_from_file(module_name, name, manifest_path, where)
        module_name = str((manifest_path.parent / module_name).resolve())
    else:
        module = _module_from_path(module_name, name, where)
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


def _module_from_path(module_name: str, name: str, where: str) -> ModuleType:
    try:
        return importlib.import_module(module_name)
    except ModuleNotFoundError as err:
        raise DecoderError(
            f"{where}: cannot import module '{module_name}' of decoder '{name}': {err}. Install "
            "the package that provides it, put its folder on PYTHONPATH, or name the file "
            "relative to the manifest ('./my_decoder.py:decode')."
        ) from err
    except (Exception, SystemExit) as err:  # the module's own code runs: anything may happen
        raise DecoderError(
            f"{where}: importing module '{module_name}' of decoder '{name}' failed: "
            f"{describe_failure(err)}. Fix the module (python -c 'import {module_name}' "
            "shows the traceback)."
        ) from err


def _module_from_file(file: str, name: str, manifest_path: Path, where: str) -> ModuleType:
    """The module of a decoder file named relative to the manifest (``./heads.py``), loaded
    once per resolved path under a private module name, so two manifests' ``decode.py``
    files stay apart."""
    path = (manifest_path.parent / file).resolve()
    if not path.is_file():
        raise DecoderError(
            f"{where}: decoder '{name}' names {path}, which does not exist; the path is "
            "relative to the manifest's folder."
        )
    key = f"_semfuse_user_decoder_{hashlib.sha1(str(path).encode()).hexdigest()[:12]}"
    if key in sys.modules:
        return sys.modules[key]
    spec = importlib.util.spec_from_file_location(key, path)
    if spec is None or spec.loader is None:
        raise DecoderError(f"{where}: decoder '{name}': {path} is not a Python module.")
    module = importlib.util.module_from_spec(spec)
    sys.modules[key] = module
    try:
        spec.loader.exec_module(module)
    except (Exception, SystemExit) as err:  # the module's own code runs: anything may happen
        del sys.modules[key]
        raise DecoderError(
            f"{where}: importing {path} of decoder '{name}' failed: {describe_failure(err)}. "
            f"Fix the file (python {path} shows the traceback)."
        ) from err
    return module


def describe_failure(err: BaseException) -> str:
    """One line for what a user decoder's module or function raised."""
    if isinstance(err, SystemExit):
        return f"it called sys.exit({err.code!r})"
    if isinstance(err, SyntaxError):
        return f"SyntaxError: {err.msg} ({err.filename}, line {err.lineno})"
    text = " ".join(str(err).split())
    return f"{type(err).__name__}: {text}" if text else type(err).__name__
