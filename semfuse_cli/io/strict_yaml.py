"""The one YAML reader of every file a user writes for semfuse: configs, model manifests,
annotated-map sidecars, taxonomies and label maps.

It is PyYAML's safe loader (no code runs, C-accelerated where available) that rejects a
key given twice in one mapping: PyYAML keeps the last one silently, so a config with two
``fusion:`` sections ran with half of what its author wrote. Merge keys (``<<: *base``)
still override what they merge. Errors are ``yaml.YAMLError``; :func:`describe_yaml_error`
says one on one line (line, column, problem), for the caller to prefix with the file.

Example::

    try:
        data = load_yaml(path.read_text(encoding="utf-8"))
    except yaml.YAMLError as err:
        raise ConfigError(f"{path} is not valid YAML {describe_yaml_error(err)}") from err
"""

from __future__ import annotations

from typing import Any

import yaml

_BaseLoader: type[yaml.SafeLoader] = getattr(yaml, "CSafeLoader", yaml.SafeLoader)
_MERGE_TAG = "tag:yaml.org,2002:merge"


class DuplicateKeyError(yaml.constructor.ConstructorError):
    """A mapping gives the same key twice."""


class _StrictLoader(_BaseLoader):  # type: ignore[misc, valid-type]
    """Safe YAML loading that rejects duplicate keys."""


def _construct_mapping(loader: yaml.SafeLoader, node: yaml.MappingNode) -> dict[Any, Any]:
    seen: dict[Any, int] = {}
    for key_node, _ in node.value:
        if key_node.tag == _MERGE_TAG:
            continue  # merged keys may be overridden; only the mapping's own keys count
        key = loader.construct_object(key_node, deep=True)
        try:
            first = seen.get(key)
        except TypeError:
            continue  # an unhashable key: construct_mapping reports it
        if first is not None:
            raise DuplicateKeyError(
                "while reading a mapping",
                node.start_mark,
                f"found duplicate key {key!r} (first on line {first + 1}); a key may appear "
                "once per mapping",
                key_node.start_mark,
            )
        seen[key] = key_node.start_mark.line
    return loader.construct_mapping(node, deep=True)


_StrictLoader.add_constructor(yaml.resolver.BaseResolver.DEFAULT_MAPPING_TAG, _construct_mapping)


def load_yaml(text: str) -> Any:
    """The document in ``text``, safely and strictly (duplicate keys raise
    :class:`DuplicateKeyError`, a ``yaml.YAMLError``)."""
    return yaml.load(text, Loader=_StrictLoader)  # a SafeLoader subclass: no code runs


def describe_yaml_error(err: yaml.YAMLError) -> str:
    """One line: where (``at line L, column C``, 1-based) and what (PyYAML's own text
    spans several lines and names ``<unicode string>``)."""
    if not isinstance(err, yaml.MarkedYAMLError):
        return " ".join(str(err).split())
    mark = err.problem_mark or err.context_mark
    where = f"at line {mark.line + 1}, column {mark.column + 1}: " if mark else ""
    context = f" ({err.context})" if err.context and not isinstance(err, DuplicateKeyError) else ""
    return f"{where}{err.problem or 'cannot parse'}{context}"
