"""The JSON and YAML mapping readers: each failure in the caller's own words."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest

from semfuse_cli.errors import SemfuseError
from semfuse_cli.io.mapping_files import FileWording, read_json_object, read_yaml_mapping


def _yaml(path: Path, *, missing: str | None = None, empty_ok: bool = False) -> dict[str, Any]:
    wording = FileWording(
        unreadable="cannot read {path}: {err}",
        not_mapping="{path} holds a {kind}",
        malformed="{path} is bad YAML {err}",
        missing=missing,
    )
    return read_yaml_mapping(path, SemfuseError, wording, empty_ok=empty_ok)


def _json(path: Path) -> dict[str, Any]:
    wording = FileWording(unreadable="no {path}: {err}", not_mapping="{path} is a {kind}")
    return read_json_object(path, SemfuseError, wording)


@pytest.mark.parametrize(
    ("content", "match"),
    [
        (b"a: 1\na: 2\n", r"bad YAML .*duplicate key 'a'"),
        (b"- 1\n", r"holds a list"),
        (b"\xff\xfe", r"cannot read .*codec"),
        (b"", r"holds a NoneType"),
    ],
)
def test_yaml_failures(tmp_path: Path, content: bytes, match: str) -> None:
    path = tmp_path / "c.yaml"
    path.write_bytes(content)
    with pytest.raises(SemfuseError, match=match):
        _yaml(path)


def test_yaml_missing_and_empty(tmp_path: Path) -> None:
    path = tmp_path / "c.yaml"
    with pytest.raises(SemfuseError, match=r"cannot read .*No such file"):
        _yaml(path)
    with pytest.raises(SemfuseError, match=r"c\.yaml is missing"):
        _yaml(path, missing="{path} is missing")
    path.write_text("", encoding="utf-8")
    assert _yaml(path, empty_ok=True) == {}
    path.write_text("b: [1, 2]\n", encoding="utf-8")
    assert _yaml(path) == {"b": [1, 2]}


def test_json_object(tmp_path: Path) -> None:
    path = tmp_path / "m.json"
    with pytest.raises(SemfuseError, match=r"no .*m\.json: .*No such file"):
        _json(path)
    path.write_text("[1]", encoding="utf-8")
    with pytest.raises(SemfuseError, match=r"m\.json is a list"):
        _json(path)
    path.write_text("{bad", encoding="utf-8")
    with pytest.raises(SemfuseError, match=r"no .*m\.json: Expecting property name"):
        _json(path)
    path.write_text('{"a": 1}', encoding="utf-8")
    assert _json(path) == {"a": 1}
