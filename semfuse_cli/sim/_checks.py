"""Value checks of the simulator's settings: each raises ``SimConfigError`` naming the key."""

from __future__ import annotations

import math
from typing import Any

from semfuse_cli.sim.errors import SimConfigError


def number(
    key: str,
    value: object,
    lo: float | None = None,
    hi: float | None = None,
    *,
    open_lo: bool = False,
) -> float:
    """A finite number in ``[lo, hi]`` (``(lo, hi]`` with ``open_lo``)."""
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise SimConfigError(f"{key} must be a number, got {value!r} ({type(value).__name__}).")
    out = float(value)
    if not math.isfinite(out):
        raise SimConfigError(f"{key} must be finite, got {value!r}.")
    if lo is not None and (out < lo or (open_lo and out == lo)):
        bound = f"> {lo}" if open_lo else f">= {lo}"
        raise SimConfigError(f"{key} must be {bound}, got {value!r}.")
    if hi is not None and out > hi:
        raise SimConfigError(f"{key} must be <= {hi}, got {value!r}.")
    return out


def integer(key: str, value: object, lo: int | None = None, hi: int | None = None) -> int:
    """An ``int`` (not a bool) in ``[lo, hi]``."""
    if isinstance(value, bool) or not isinstance(value, int):
        raise SimConfigError(f"{key} must be an integer, got {value!r} ({type(value).__name__}).")
    if (lo is not None and value < lo) or (hi is not None and value > hi):
        raise SimConfigError(f"{key} must lie in [{lo}, {hi}], got {value}.")
    return value


def choice(key: str, value: object, choices: tuple[Any, ...]) -> None:
    """One of ``choices``."""
    if value not in choices:
        raise SimConfigError(f"{key} must be one of {', '.join(map(str, choices))}; got {value!r}.")


def flag(key: str, value: object) -> None:
    """A bool."""
    if not isinstance(value, bool):
        raise SimConfigError(f"{key} must be true or false, got {value!r}.")


def vector(key: str, value: object, n: int = 3) -> None:
    """A tuple of ``n`` numbers."""
    if not isinstance(value, tuple) or len(value) != n:
        raise SimConfigError(f"{key} must be a list of {n} numbers, got {value!r}.")
    for i, v in enumerate(value):
        number(f"{key}[{i}]", v)


def text(key: str, value: object) -> None:
    """A non-empty string."""
    if not isinstance(value, str) or not value:
        raise SimConfigError(f"{key} must be a non-empty string, got {value!r}.")
