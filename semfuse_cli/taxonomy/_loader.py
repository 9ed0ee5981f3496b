"""Load and validate ``taxonomy.yaml`` and the label map files it lists.

Every problem is a :class:`TaxonomyError` that names the file and the key, says what was
found and what is expected. The loader reads YAML strictly: a key that appears twice in one
mapping is an error (PyYAML would silently keep the last one, hiding a duplicated id).
"""

from __future__ import annotations

import functools
import re
from collections.abc import Mapping
from pathlib import Path
from typing import Any, cast

import numpy as np

from semfuse_cli.io.mapping_files import FileWording, read_yaml_mapping
from semfuse_cli.taxonomy._taxonomy import MAX_LABEL_ID, ClassInfo, Color, LabelMap, Taxonomy
from semfuse_cli.taxonomy.errors import TaxonomyError

BUNDLED_TAXONOMY = Path(__file__).with_name("taxonomy.yaml")
TAXONOMY_FILENAME = "taxonomy.yaml"

# Source ids index a dense lookup table; 16 bits covers every label set we know
# (SemanticKITTI's semantic ids are the low 16 bits of a label) and bounds its memory.
MAX_SOURCE_ID = 0xFFFF

_NAME_RE = re.compile(r"^[A-Za-z][A-Za-z0-9_\-]*$")

_CLASS_REQUIRED = ("id", "name", "color", "dynamic", "smoothing_alpha")
_CLASS_OPTIONAL = ("detectable",)
_TAXONOMY_REQUIRED = ("classes", "unlabeled")
_TAXONOMY_OPTIONAL = ("name", "label_maps")
_UNLABELED_REQUIRED = ("id", "name")
_UNLABELED_OPTIONAL = ("color",)
_MAP_REQUIRED = ("labels", "learning_map")
# train_map is provenance (SemanticKITTI's own raw -> training id map), checked, not used.
_MAP_OPTIONAL = ("source", "description", "reference", "aliases", "train_map")


# --------------------------------------------------------------------------- YAML reading


def _read_yaml(path: Path, what: str) -> dict[str, Any]:
    wording = FileWording(
        missing=what + " {path} does not exist. Check the path, or pass None to "
        "load_taxonomy() for the bundled taxonomy.",
        unreadable="cannot read " + what + " {path}: {err}.",
        malformed="{path}: malformed YAML {err}. Fix the file.",
        not_mapping="{path}: expected a YAML mapping at the top level, got {kind}.",
    )
    return read_yaml_mapping(path, TaxonomyError, wording)


# --------------------------------------------------------------------------- value checks


def _fail(path: Path, key: str, problem: str) -> TaxonomyError:
    return TaxonomyError(f"{path}: key '{key}': {problem}")


def _check_keys(
    path: Path,
    key: str,
    value: Mapping[Any, Any],
    required: tuple[str, ...],
    optional: tuple[str, ...],
) -> None:
    missing = [k for k in required if k not in value]
    if missing:
        raise _fail(path, key, f"missing {', '.join(missing)} (required: {', '.join(required)}).")
    unknown = [str(k) for k in value if k not in required + optional]
    if unknown:
        allowed = ", ".join(required + optional)
        raise _fail(path, key, f"unknown key(s) {', '.join(unknown)}; allowed: {allowed}.")


def _mapping(path: Path, key: str, value: object) -> dict[Any, Any]:
    if not isinstance(value, dict):
        raise _fail(path, key, f"expected a mapping, got {type(value).__name__} {value!r}.")
    return value


def _int(path: Path, key: str, value: object, lo: int, hi: int) -> int:
    # bool is an int subclass in Python and YAML's `yes` is True: reject it explicitly.
    if isinstance(value, bool) or not isinstance(value, int):
        raise _fail(path, key, f"expected an integer, got {value!r}.")
    if not lo <= value <= hi:
        raise _fail(path, key, f"{value} is outside {lo}..{hi}.")
    return value


def _bool(path: Path, key: str, value: object) -> bool:
    if not isinstance(value, bool):
        raise _fail(path, key, f"expected true or false, got {value!r}.")
    return value


def _str(path: Path, key: str, value: object) -> str:
    if not isinstance(value, str) or not value.strip() or value != value.strip():
        raise _fail(path, key, f"expected a non-empty string without outer spaces, got {value!r}.")
    return value


def _class_name(path: Path, key: str, value: object) -> str:
    name = _str(path, key, value)
    if not _NAME_RE.match(name):
        raise _fail(
            path,
            key,
            f"class name {name!r} must start with a letter and contain only "
            "letters, digits, '_' and '-'.",
        )
    return name


def _color(path: Path, key: str, value: object) -> Color:
    ok = (
        isinstance(value, list)
        and len(value) == 3
        and all(isinstance(v, int) and not isinstance(v, bool) and 0 <= v <= 255 for v in value)
    )
    if not ok:
        raise _fail(path, key, f"a colour is [r, g, b] with integers 0..255, got {value!r}.")
    rgb = cast("list[int]", value)
    return (rgb[0], rgb[1], rgb[2])


def _alpha(path: Path, key: str, value: object) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not 0.0 < value <= 1.0:
        raise _fail(path, key, f"smoothing_alpha must be a number in (0, 1], got {value!r}.")
    return float(value)


# --------------------------------------------------------------------------- taxonomy.yaml


def _parse_class(path: Path, key: str, entry: object) -> ClassInfo:
    e = _mapping(path, key, entry)
    _check_keys(path, key, e, _CLASS_REQUIRED, _CLASS_OPTIONAL)
    return ClassInfo(
        id=_int(path, f"{key}.id", e["id"], 0, MAX_LABEL_ID - 1),
        name=_class_name(path, f"{key}.name", e["name"]),
        color=_color(path, f"{key}.color", e["color"]),
        dynamic=_bool(path, f"{key}.dynamic", e["dynamic"]),
        smoothing_alpha=_alpha(path, f"{key}.smoothing_alpha", e["smoothing_alpha"]),
        detectable=_bool(path, f"{key}.detectable", e.get("detectable", False)),
    )


def _parse_classes(path: Path, value: object) -> tuple[ClassInfo, ...]:
    if not isinstance(value, list) or not value:
        raise _fail(path, "classes", f"expected a non-empty list of classes, got {value!r}.")
    classes = [_parse_class(path, f"classes[{i}]", e) for i, e in enumerate(value)]
    first: dict[int, int] = {}
    for i, c in enumerate(classes):
        if c.id in first:
            raise _fail(
                path,
                f"classes[{i}].id",
                f"duplicate class id {c.id} (also classes[{first[c.id]}]); ids must be unique.",
            )
        first[c.id] = i
    expected = set(range(len(classes)))
    if set(first) != expected:
        missing = sorted(expected - set(first))
        extra = sorted(set(first) - expected)
        raise _fail(
            path,
            "classes",
            f"class ids must be contiguous 0..{len(classes) - 1} (one score column each); "
            f"missing {missing}, out of range {extra}.",
        )
    _check_unique(path, "classes", [c.name for c in classes], "name")
    return tuple(sorted(classes, key=lambda c: c.id))


def _check_unique(path: Path, key: str, values: list[Any], what: str) -> None:
    seen: set[Any] = set()
    for v in values:
        if v in seen:
            raise _fail(path, key, f"{what} {v!r} is used by more than one class; make it unique.")
        seen.add(v)


def _parse_unlabeled(path: Path, value: object, num_classes: int) -> tuple[int, str, Color]:
    u = _mapping(path, "unlabeled", value)
    _check_keys(path, "unlabeled", u, _UNLABELED_REQUIRED, _UNLABELED_OPTIONAL)
    uid = _int(path, "unlabeled.id", u["id"], num_classes, MAX_LABEL_ID)
    name = _class_name(path, "unlabeled.name", u["name"])
    color = _color(path, "unlabeled.color", u.get("color", [0, 0, 0]))
    return uid, name, color


def _load(path: Path) -> Taxonomy:
    if path.is_dir():
        path = path / TAXONOMY_FILENAME
    data = _read_yaml(path, "taxonomy file")
    _check_keys(path, "(top level)", data, _TAXONOMY_REQUIRED, _TAXONOMY_OPTIONAL)
    classes = _parse_classes(path, data["classes"])
    uid, uname, ucolor = _parse_unlabeled(path, data["unlabeled"], len(classes))
    names = [c.name for c in classes]
    if uname in names:
        raise _fail(path, "unlabeled.name", f"{uname!r} is also a scored class name.")
    _check_unique(path, "classes", [c.color for c in classes] + [ucolor], "colour")
    set_name = _str(path, "name", data.get("name", path.stem))
    targets = {c.name: c.id for c in classes} | {uname: uid}
    maps: dict[str, LabelMap] = {}
    for source, filename in _mapping(path, "label_maps", data.get("label_maps", {})).items():
        src = _class_name(path, "label_maps", source)
        fname = _str(path, f"label_maps.{src}", filename)
        maps[src] = _load_label_map(path.parent / fname, src, targets, uid)
    return Taxonomy(
        classes=classes,
        unlabeled_id=uid,
        unlabeled_name=uname,
        unlabeled_color=ucolor,
        label_maps=maps,
        name=set_name,
        path=path,
    )


# --------------------------------------------------------------------------- label maps


def _id_keyed(path: Path, key: str, value: object) -> dict[int, Any]:
    m = _mapping(path, key, value)
    if not m:
        raise _fail(path, key, "is empty; list at least one source id.")
    for k in m:
        _int(path, f"{key}.{k}", k, 0, MAX_SOURCE_ID)
    return m


def _load_label_map(path: Path, source: str, targets: Mapping[str, int], uid: int) -> LabelMap:
    data = _read_yaml(path, f"label map file of {source!r}")
    _check_keys(path, "(top level)", data, _MAP_REQUIRED, _MAP_OPTIONAL)
    if "source" in data and data["source"] != source:
        raise _fail(
            path,
            "source",
            f"says {data['source']!r} but the taxonomy lists this file as "
            f"{source!r}; make them agree.",
        )
    raw_labels = _id_keyed(path, "labels", data["labels"])
    labels = {i: _str(path, f"labels.{i}", n) for i, n in raw_labels.items()}
    if len(set(labels.values())) != len(labels):
        dup = sorted({n for n in labels.values() if list(labels.values()).count(n) > 1})
        raise _fail(path, "labels", f"source class names repeat: {dup}; names must be unique.")
    learning = _id_keyed(path, "learning_map", data["learning_map"])
    unmapped = sorted(set(labels) - set(learning))
    undefined = sorted(set(learning) - set(labels))
    if unmapped or undefined:
        raise _fail(
            path,
            "learning_map",
            f"must map exactly the ids of 'labels': ids without a target "
            f"{unmapped}, targets for ids not in 'labels' {undefined}.",
        )
    lut = np.full(max(labels) + 1, uid, dtype=np.int32)
    for sid, target in learning.items():
        if not isinstance(target, str) or target not in targets:
            raise _fail(
                path,
                f"learning_map.{sid}",
                f"{labels[sid]!r} maps to unknown fused class {target!r}; the fused classes "
                f"are: {', '.join(targets)}. Use one of these names.",
            )
        lut[sid] = targets[target]
    aliases = _parse_aliases(path, data.get("aliases", {}), labels)
    if "train_map" in data:
        for sid, tid in _id_keyed(path, "train_map", data["train_map"]).items():
            _int(path, f"train_map.{sid}", tid, 0, MAX_SOURCE_ID)
            if sid not in labels:
                raise _fail(path, f"train_map.{sid}", "is not an id of 'labels'.")
    return LabelMap(
        source=source,
        names=labels,
        lut=lut,
        unlabeled_id=uid,
        aliases=aliases,
        description=_str(path, "description", data.get("description", source)),
    )


def _parse_aliases(path: Path, value: object, labels: Mapping[int, str]) -> dict[str, int]:
    aliases: dict[str, int] = {}
    by_name = {n: i for i, n in labels.items()}
    for alias, sid in _mapping(path, "aliases", value).items():
        a = _str(path, "aliases", alias)
        i = _int(path, f"aliases.{a}", sid, 0, MAX_SOURCE_ID)
        if i not in labels:
            raise _fail(path, f"aliases.{a}", f"source id {i} is not in 'labels'.")
        if by_name.get(a, i) != i:
            raise _fail(path, f"aliases.{a}", f"is already the name of source id {by_name[a]}.")
        aliases[a] = i
    return aliases


# --------------------------------------------------------------------------- public entry


@functools.cache
def _load_bundled() -> Taxonomy:
    return _load(BUNDLED_TAXONOMY)


def load_taxonomy(path: Path | str | None = None) -> Taxonomy:
    """Load a taxonomy and all its label maps, validating them.

    Args:
        path: a ``taxonomy.yaml`` file, or a folder holding one; its ``label_maps`` files are
            read relative to it. None loads the taxonomy bundled with semfuse (cached: every
            call returns the same object).

    Returns:
        The validated :class:`Taxonomy`.

    Raises:
        TaxonomyError: a file is missing or malformed, or its content is inconsistent; the
            message names the file and the key.
    """
    if path is None:
        return _load_bundled()
    return _load(Path(path))
