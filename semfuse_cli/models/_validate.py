"""Strict reading of manifest YAML: unknown keys, wrong types and duplicate keys are errors
that name the file and the dotted key."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

from semfuse_cli.models.errors import ManifestError


class Section:
    """One mapping of the manifest, read key by key; :meth:`finish` rejects leftovers."""

    def __init__(self, path: Path, prefix: str, data: object) -> None:
        if not isinstance(data, Mapping):
            raise ManifestError(path, prefix, f"must be a mapping, got {_kind(data)}.")
        self.path = path
        self.prefix = prefix
        self._data: dict[Any, Any] = dict(data)
        self._used: set[str] = set()

    def key(self, name: str) -> str:
        return f"{self.prefix}.{name}" if self.prefix else name

    def has(self, name: str) -> bool:
        return name in self._data

    def raw(self, name: str, default: Any = None) -> Any:
        self._used.add(name)
        return self._data.get(name, default)

    def fail(self, name: str, problem: str) -> ManifestError:
        return ManifestError(self.path, self.key(name), problem)

    def string(self, name: str, default: str | None = None, choices: tuple[str, ...] = ()) -> str:
        value = self.raw(name, default)
        if value is None:
            raise self.fail(
                name, "is required" + (f"; one of {', '.join(choices)}." if choices else ".")
            )
        if not isinstance(value, str):
            raise self.fail(name, f"must be a string, got {_kind(value)}.")
        if choices and value not in choices:
            raise self.fail(name, f"is '{value}'; it must be one of {', '.join(choices)}.")
        return value

    def optional_string(self, name: str) -> str | None:
        value = self.raw(name)
        if value is not None and not isinstance(value, str):
            raise self.fail(name, f"must be a string, got {_kind(value)}.")
        return value

    def integer(self, name: str, default: int | None = None, minimum: int = 0) -> int:
        value = self.raw(name, default)
        if value is None:
            raise self.fail(name, "is required (an integer).")
        if isinstance(value, bool) or not isinstance(value, int):
            raise self.fail(name, f"must be an integer, got {_kind(value)}.")
        if value < minimum:
            raise self.fail(name, f"is {value}; it must be at least {minimum}.")
        return value

    def optional_integer(self, name: str, minimum: int = 0) -> int | None:
        return None if self.raw(name) is None else self.integer(name, minimum=minimum)

    def number(
        self,
        name: str,
        default: float | None = None,
        lo: float | None = None,
        hi: float | None = None,
    ) -> float:
        value = self.raw(name, default)
        if value is None:
            raise self.fail(name, "is required (a number).")
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise self.fail(name, f"must be a number, got {_kind(value)}.")
        if (lo is not None and value < lo) or (hi is not None and value > hi):
            raise self.fail(name, f"is {value}; it must lie in [{lo}, {hi}].")
        return float(value)

    def optional_number(self, name: str) -> float | None:
        return None if self.raw(name) is None else self.number(name)

    def boolean(self, name: str, default: bool) -> bool:
        value = self.raw(name, default)
        if not isinstance(value, bool):
            raise self.fail(name, f"must be true or false, got {_kind(value)}.")
        return value

    def numbers(self, name: str, default: tuple[float, ...], length: int) -> tuple[float, ...]:
        value = self.raw(name, list(default))
        if isinstance(value, int | float) and not isinstance(value, bool):
            value = [value] * length
        if not isinstance(value, list) or not all(
            isinstance(v, int | float) and not isinstance(v, bool) for v in value
        ):
            raise self.fail(name, f"must be a list of {length} numbers, got {_kind(value)}.")
        if len(value) != length:
            raise self.fail(name, f"has {len(value)} values; the input has {length} channels.")
        return tuple(float(v) for v in value)

    def strings(self, name: str, default: tuple[str, ...]) -> tuple[str, ...]:
        value = self.raw(name, list(default))
        if not isinstance(value, list) or not all(isinstance(v, str) for v in value):
            raise self.fail(name, f"must be a list of strings, got {_kind(value)}.")
        return tuple(value)

    def section(self, name: str) -> Section:
        return Section(self.path, self.key(name), self.raw(name, {}))

    def finish(self) -> None:
        unknown = sorted(str(k) for k in self._data if k not in self._used)
        if unknown:
            allowed = ", ".join(sorted(self._used))
            raise ManifestError(
                self.path,
                self.key(unknown[0]),
                f"is not a known key here; the known keys are {allowed}. Check the spelling "
                "(see docs/models.md, 'Manifest reference').",
            )


def _kind(value: object) -> str:
    return "nothing" if value is None else f"{type(value).__name__} {value!r}"
