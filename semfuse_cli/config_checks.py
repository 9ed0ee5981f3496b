"""The checks every stage's config runs on its values; each message names the key.

Each check takes the exception class to raise (``error``): :class:`ConfigError` or a
package's subclass of it (``FusionConfigError``, ...), so a package keeps its own error
type and every package words the same mistake the same way.

Example::

    check_int("sync.rgb", "tolerance_ns", -1, 0)  # "sync.rgb.tolerance_ns must be >= 0, got -1."
    cfg = build_section(TrajectoryConfig, data, "geometry.trajectory")
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import fields
from typing import Any, TypeVar

import numpy as np

from semfuse_cli.errors import ConfigError

T = TypeVar("T")


def config_key(section: str, name: str) -> str:
    """The dotted key ``section.name`` (``name`` alone at the top level)."""
    return f"{section}.{name}" if section else name


def check_int(
    section: str,
    name: str,
    value: object,
    minimum: int | None = None,
    *,
    error: type[ConfigError] = ConfigError,
) -> int:
    """``value`` as an ``int`` (bools rejected) at least ``minimum``."""
    if isinstance(value, bool) or not isinstance(value, int | np.integer):
        raise error(
            f"{config_key(section, name)} must be an integer, got {value!r} "
            f"({type(value).__name__})."
        )
    if minimum is not None and value < minimum:
        raise error(f"{config_key(section, name)} must be >= {minimum}, got {value}.")
    return int(value)


def check_int_range(
    key: str,
    value: object,
    low: int,
    high: int | None = None,
    *,
    error: type[ConfigError] = ConfigError,
) -> int:
    """``value`` as a plain ``int`` in ``[low, high]`` (``high`` None: no upper bound)."""
    if isinstance(value, bool) or not isinstance(value, int) or value < low:
        raise error(f"{key} must be an integer >= {low}, got {value!r}.")
    if high is not None and value > high:
        raise error(f"{key} must be an integer in [{low}, {high}], got {value!r}.")
    return value


def check_float(
    section: str,
    name: str,
    value: object,
    minimum: float | None = None,
    allow_inf: bool = False,
    *,
    error: type[ConfigError] = ConfigError,
) -> float:
    """``value`` as a finite (or, if allowed, infinite) ``float`` at least ``minimum``."""
    if isinstance(value, bool) or not isinstance(value, int | float | np.floating | np.integer):
        raise error(
            f"{config_key(section, name)} must be a number, got {value!r} ({type(value).__name__})."
        )
    out = float(value)
    if math.isnan(out) or (math.isinf(out) and not allow_inf):
        raise error(f"{config_key(section, name)} must be finite, got {value!r}.")
    if minimum is not None and out < minimum:
        raise error(f"{config_key(section, name)} must be >= {minimum}, got {value!r}.")
    return out


def check_choice(
    section: str,
    name: str,
    value: object,
    choices: Sequence[str],
    *,
    error: type[ConfigError] = ConfigError,
) -> str:
    """``value`` if it is one of ``choices``; the message lists them."""
    if not isinstance(value, str) or value not in choices:
        raise error(
            f"{config_key(section, name)} must be one of {', '.join(choices)}; got {value!r}."
        )
    return value


def check_bool(
    section: str, name: str, value: object, *, error: type[ConfigError] = ConfigError
) -> bool:
    """``value`` if it is a ``bool``."""
    if not isinstance(value, bool):
        raise error(f"{config_key(section, name)} must be true or false, got {value!r}.")
    return value


def check_members(
    key: str,
    items: Sequence[str],
    allowed: Sequence[str],
    what: str,
    *,
    error: type[ConfigError] = ConfigError,
) -> None:
    """Every one of ``items`` is in ``allowed``; the message names the first that is not
    as ``what`` (e.g. "a label source") and lists the choices."""
    bad = [v for v in items if v not in allowed]
    if bad:
        raise error(f"{key}: {bad[0]!r} is not {what}; choose from {', '.join(allowed)}.")


def check_mapping(
    value: object, key: str, *, error: type[ConfigError] = ConfigError
) -> Mapping[str, Any]:
    """``value`` if it is a mapping (a YAML section)."""
    if not isinstance(value, Mapping):
        raise error(f"{key} must be a mapping, got {type(value).__name__}.")
    return value


def check_sections(
    data: object,
    section: str,
    known: Sequence[str],
    *,
    error: type[ConfigError] = ConfigError,
) -> Mapping[str, Any]:
    """``data`` as the mapping of a section whose keys are sub-sections in ``known``."""
    mapping = check_mapping(data, section, error=error)
    unknown = sorted(set(mapping) - set(known))
    if unknown:
        raise error(
            f"{section}.{unknown[0]} is not a known section; {section} accepts: {', '.join(known)}."
        )
    return mapping


def build_section(
    cls: type[T],
    data: Mapping[str, Any] | None,
    section: str,
    *,
    error: type[ConfigError] = ConfigError,
) -> T:
    """Construct the dataclass ``cls`` from a mapping, rejecting unknown keys by name."""
    if data is None:
        return cls()
    mapping = check_mapping(data, section, error=error)
    allowed = [f.name for f in fields(cls)]  # type: ignore[arg-type]
    unknown = sorted(set(mapping) - set(allowed))
    if unknown:
        raise error(
            f"{config_key(section, str(unknown[0]))} is not a known setting; "
            f"the {section} section accepts: {', '.join(allowed)}."
        )
    try:
        return cls(**mapping)
    except TypeError as err:  # a required key is missing
        raise error(f"{section}: {err}; it accepts: {', '.join(allowed)}.") from err


def build_sections(
    cls: type[T],
    data: Mapping[str, Any] | None,
    section: str,
    parts: Mapping[str, type[Any]],
    *,
    error: type[ConfigError] = ConfigError,
) -> T:
    """Construct the dataclass ``cls``, whose fields are the sub-sections ``parts`` of
    ``section`` (name -> dataclass), from a mapping; a missing sub-section takes its
    defaults, an unknown one is rejected by name."""
    if data is None:
        return cls()
    mapping = check_sections(data, section, list(parts), error=error)
    built = {
        name: build_section(kind, mapping.get(name), f"{section}.{name}", error=error)
        for name, kind in parts.items()
    }
    return cls(**built)
