"""Reading a JSON or YAML file whose top level must be a mapping, for the stage packages.

Each caller names its own error class and says in a :class:`FileWording`, as ``str.format``
templates, what went wrong in its own words: ``{path}`` is the file; ``{err}`` the cause of an
unreadable or malformed file (YAML: its line, column and problem); ``{kind}`` the type found
instead of a mapping.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

from semfuse_cli.errors import SemfuseError
from semfuse_cli.io.strict_yaml import describe_yaml_error, load_yaml

#: Builds the caller's error from its message.
MakeError = Callable[[str], SemfuseError]


@dataclass(frozen=True, slots=True)
class FileWording:
    """What a reader says of a file it cannot use (templates: see the module doc).

    ``malformed`` (no JSON or YAML) and ``missing`` (no such file) default to ``unreadable``.
    """

    unreadable: str
    not_mapping: str
    malformed: str | None = None
    missing: str | None = None


def read_json_object(path: Path, error: MakeError, wording: FileWording) -> dict[str, Any]:
    """The JSON object in ``path``.

    Raises:
        SemfuseError: ``error`` of the ``wording`` that says what is wrong.
    """
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError) as err:
        template = wording.malformed if isinstance(err, ValueError) else wording.unreadable
        raise error((template or wording.unreadable).format(path=path, err=err)) from err
    if not isinstance(data, dict):
        raise error(wording.not_mapping.format(path=path, kind=type(data).__name__))
    return data


def read_yaml_mapping(
    path: Path, error: MakeError, wording: FileWording, *, empty_ok: bool = False
) -> dict[str, Any]:
    """The mapping in the YAML file ``path``, read strictly (a key given twice is an error);
    with ``empty_ok`` an empty file is an empty mapping.

    Raises:
        SemfuseError: ``error`` of the ``wording`` that says what is wrong.
    """
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError as err:
        if wording.missing is None:
            raise error(wording.unreadable.format(path=path, err=err)) from err
        raise error(wording.missing.format(path=path)) from None
    except (OSError, UnicodeDecodeError) as err:
        raise error(wording.unreadable.format(path=path, err=err)) from err
    try:
        data = load_yaml(text)
    except yaml.YAMLError as err:
        malformed = wording.malformed or wording.unreadable
        raise error(malformed.format(path=path, err=describe_yaml_error(err))) from err
    if data is None and empty_ok:
        return {}
    if not isinstance(data, dict):
        raise error(wording.not_mapping.format(path=path, kind=type(data).__name__))
    return data
