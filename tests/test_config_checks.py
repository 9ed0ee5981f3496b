"""semfuse_cli.config_checks: every check names the key and raises the class it is given."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pytest

from semfuse_cli.config_checks import (
    build_section,
    check_bool,
    check_choice,
    check_float,
    check_int,
    check_int_range,
    check_mapping,
    check_members,
    check_sections,
)
from semfuse_cli.errors import ConfigError
from semfuse_cli.fusion.errors import FusionConfigError


@dataclass(frozen=True)
class _Section:
    a: int = 1
    b: str = "x"


def test_values_pass_through_converted() -> None:
    assert check_int("s", "n", np.int64(3), 0) == 3 and isinstance(check_int("s", "n", 3), int)
    assert check_float("s", "x", 2, 0.0) == 2.0
    assert check_float("s", "x", float("inf"), allow_inf=True) == float("inf")
    assert check_choice("s", "c", "b", ("a", "b")) == "b"
    assert check_bool("", "flag", True) is True
    assert check_int_range("k", 51, 0, 51) == 51
    assert check_sections({"tf": {}}, "geometry", ["trajectory", "tf"]) == {"tf": {}}
    assert build_section(_Section, {"b": "y"}, "sec") == _Section(1, "y")
    assert build_section(_Section, None, "sec") == _Section()
    check_members("sources", ["lidar"], ("lidar", "fused"), "a label source")


@pytest.mark.parametrize(
    ("call", "message"),
    [
        (lambda: check_int("s", "n", True), r"s\.n must be an integer, got True \(bool\)\."),
        (lambda: check_int("s", "n", -1, 0), r"s\.n must be >= 0, got -1\."),
        (lambda: check_float("s", "x", "1"), r"s\.x must be a number, got '1' \(str\)\."),
        (lambda: check_float("s", "x", float("nan")), r"s\.x must be finite, got nan\."),
        (lambda: check_float("s", "x", -0.5, 0.0), r"s\.x must be >= 0\.0, got -0\.5\."),
        (lambda: check_choice("s", "c", "z", ("a", "b")), r"s\.c must be one of a, b; got 'z'\."),
        (lambda: check_bool("", "flag", 1), r"^flag must be true or false, got 1\.$"),
        (lambda: check_int_range("k", -1, 0), r"k must be an integer >= 0, got -1\."),
        (lambda: check_int_range("k", 52, 0, 51), r"k must be an integer in \[0, 51\], got 52\."),
        (lambda: check_mapping([1], "models"), r"models must be a mapping, got list\."),
        (
            lambda: check_sections({"camera": {}}, "geometry", ["trajectory", "tf"]),
            r"geometry\.camera is not a known section; geometry accepts: trajectory, tf\.",
        ),
        (
            lambda: build_section(_Section, {"c": 1}, "sec"),
            r"sec\.c is not a known setting; the sec section accepts: a, b\.",
        ),
        (
            lambda: check_members("sources", ["radar"], ("lidar", "fused"), "a label source"),
            r"sources: 'radar' is not a label source; choose from lidar, fused\.",
        ),
    ],
)
def test_messages_name_the_key(call: object, message: str) -> None:
    with pytest.raises(ConfigError, match=message):
        call()  # type: ignore[operator]


def test_the_given_error_class_is_raised() -> None:
    with pytest.raises(FusionConfigError, match=r"fusion\.cloud\.w must be >= 0"):
        check_float("fusion.cloud", "w", -1.0, 0.0, error=FusionConfigError)
    with pytest.raises(FusionConfigError, match=r"fusion\.x is not a known section"):
        check_sections({"x": 1}, "fusion", ["cloud"], error=FusionConfigError)
    with pytest.raises(FusionConfigError, match="is not a known setting"):
        build_section(_Section, {"z": 1}, "fusion.cloud", error=FusionConfigError)
