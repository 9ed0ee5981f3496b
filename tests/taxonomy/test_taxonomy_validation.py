"""load_taxonomy() on broken files: each problem is a TaxonomyError naming file and key."""

from __future__ import annotations

import re
import shutil
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml

from semfuse_cli.taxonomy import BUNDLED_TAXONOMY, TaxonomyError, load_taxonomy


def _taxonomy() -> dict[str, Any]:
    return {
        "name": "tiny",
        "classes": [
            {
                "id": 0,
                "name": "ground",
                "color": [10, 20, 30],
                "dynamic": False,
                "smoothing_alpha": 0.3,
            },
            {
                "id": 1,
                "name": "person",
                "color": [200, 0, 0],
                "dynamic": True,
                "smoothing_alpha": 0.8,
                "detectable": True,
            },
            {
                "id": 2,
                "name": "thing",
                "color": [0, 0, 200],
                "dynamic": False,
                "smoothing_alpha": 0.5,
            },
        ],
        "unlabeled": {"id": 255, "name": "unlabeled", "color": [0, 0, 0]},
        "label_maps": {"toy": "map_toy.yaml"},
    }


def _label_map() -> dict[str, Any]:
    return {
        "source": "toy",
        "description": "a toy label set",
        "labels": {0: "void", 1: "pedestrian", 3: "box"},
        "learning_map": {0: "unlabeled", 1: "person", 3: "thing"},
        "aliases": {"human": 1},
    }


def _write(
    folder: Path, taxonomy: dict[str, Any] | None = None, label_map: dict[str, Any] | None = None
) -> Path:
    path = folder / "taxonomy.yaml"
    path.write_text(yaml.safe_dump(taxonomy or _taxonomy(), sort_keys=False), encoding="utf-8")
    lm = yaml.safe_dump(label_map or _label_map(), sort_keys=False)
    (folder / "map_toy.yaml").write_text(lm, encoding="utf-8")
    return path


def _raises(path: Path, pattern: str) -> pytest.ExceptionInfo[TaxonomyError]:
    with pytest.raises(TaxonomyError, match=pattern) as info:
        load_taxonomy(path)
    return info


def test_valid_tiny_taxonomy_loads(tmp_path: Path) -> None:
    tax = load_taxonomy(_write(tmp_path))
    assert tax.name == "tiny"
    assert tax.names == ("ground", "person", "thing")
    assert tax.path == tmp_path / "taxonomy.yaml"
    toy = tax.label_map("toy")
    np.testing.assert_array_equal(toy.lut, [255, 1, 255, 2])
    np.testing.assert_array_equal(toy(np.array([0, 1, 2, 3, 4])), [255, 1, 255, 2, 255])
    assert toy.id_by_name("human") == 1
    assert toy.description == "a toy label set"
    assert tax.detectable_mask.tolist() == [False, True, False]


def test_folder_path_and_str_path_load_taxonomy_yaml(tmp_path: Path) -> None:
    _write(tmp_path)
    assert load_taxonomy(tmp_path).name == "tiny"
    assert load_taxonomy(str(tmp_path / "taxonomy.yaml")).name == "tiny"


def test_copy_of_the_bundled_taxonomy_loads_from_its_folder(tmp_path: Path) -> None:
    for f in BUNDLED_TAXONOMY.parent.glob("*.yaml"):
        shutil.copy(f, tmp_path / f.name)
    tax = load_taxonomy(tmp_path)
    assert tax is not load_taxonomy()
    assert tax.names == load_taxonomy().names


def test_classes_may_be_listed_in_any_order(tmp_path: Path) -> None:
    t = _taxonomy()
    t["classes"].reverse()
    assert load_taxonomy(_write(tmp_path, t)).names == ("ground", "person", "thing")


def test_missing_taxonomy_file(tmp_path: Path) -> None:
    _raises(tmp_path / "nope.yaml", r"taxonomy file .*nope\.yaml does not exist.*None")


def test_missing_label_map_file(tmp_path: Path) -> None:
    path = _write(tmp_path)
    (tmp_path / "map_toy.yaml").unlink()
    _raises(path, r"label map file of 'toy' .*map_toy\.yaml does not exist")


def test_malformed_yaml(tmp_path: Path) -> None:
    path = tmp_path / "taxonomy.yaml"
    path.write_text("classes: [\n  {id: 0, name: road\n", encoding="utf-8")
    _raises(path, r"taxonomy\.yaml: malformed YAML at line 3, column 1: did not find expected")


def test_malformed_label_map_yaml(tmp_path: Path) -> None:
    path = _write(tmp_path)
    (tmp_path / "map_toy.yaml").write_text("labels: {0: a\nlearning_map: :\n", encoding="utf-8")
    _raises(path, r"map_toy\.yaml: malformed YAML")


def test_top_level_must_be_a_mapping(tmp_path: Path) -> None:
    path = tmp_path / "taxonomy.yaml"
    path.write_text("- just\n- a list\n", encoding="utf-8")
    _raises(path, r"taxonomy\.yaml: expected a YAML mapping at the top level, got list")
    path.write_text("", encoding="utf-8")
    _raises(path, r"expected a YAML mapping at the top level, got NoneType")


def test_missing_and_unknown_top_level_keys(tmp_path: Path) -> None:
    t = _taxonomy()
    del t["unlabeled"]
    _raises(_write(tmp_path, t), r"key '\(top level\)': missing unlabeled")
    t = _taxonomy()
    t["colour_map"] = {}
    _raises(_write(tmp_path, t), r"unknown key\(s\) colour_map; allowed: classes, unlabeled")


def test_duplicate_class_id(tmp_path: Path) -> None:
    t = _taxonomy()
    t["classes"][2]["id"] = 1
    info = _raises(_write(tmp_path, t), r"key 'classes\[2\]\.id': duplicate class id 1")
    assert str(tmp_path / "taxonomy.yaml") in str(info.value)


def test_non_contiguous_class_ids(tmp_path: Path) -> None:
    t = _taxonomy()
    t["classes"][2]["id"] = 5
    _raises(
        _write(tmp_path, t),
        r"key 'classes': class ids must be contiguous 0\.\.2 .*missing \[2\], out of range \[5\]",
    )


def test_duplicate_class_name(tmp_path: Path) -> None:
    t = _taxonomy()
    t["classes"][2]["name"] = "ground"
    _raises(_write(tmp_path, t), r"key 'classes': name 'ground' is used by more than one class")


def test_unlabeled_name_must_not_be_a_class(tmp_path: Path) -> None:
    t = _taxonomy()
    t["unlabeled"]["name"] = "thing"
    _raises(_write(tmp_path, t), r"key 'unlabeled\.name': 'thing' is also a scored class name")


@pytest.mark.parametrize(
    "color",
    [[255, 0], [0, 0, 256], [-1, 0, 0], [0.5, 0, 0], "red", [True, 0, 0], [1, 2, 3, 4]],
)
def test_bad_colour(tmp_path: Path, color: object) -> None:
    t = _taxonomy()
    t["classes"][1]["color"] = color
    _raises(
        _write(tmp_path, t),
        r"key 'classes\[1\]\.color': a colour is \[r, g, b\] with integers 0\.\.255, got "
        + re.escape(repr(color)),
    )


def test_duplicate_colour(tmp_path: Path) -> None:
    t = _taxonomy()
    t["classes"][2]["color"] = [10, 20, 30]
    _raises(_write(tmp_path, t), r"colour \(10, 20, 30\) is used by more than one class")


@pytest.mark.parametrize(
    ("key", "value", "pattern"),
    [
        ("smoothing_alpha", 0.0, r"smoothing_alpha must be a number in \(0, 1\], got 0\.0"),
        ("smoothing_alpha", 1.5, r"smoothing_alpha must be a number in \(0, 1\], got 1\.5"),
        ("smoothing_alpha", "high", r"smoothing_alpha must be a number"),
        ("dynamic", "yes please", r"classes\[0\]\.dynamic': expected true or false"),
        ("detectable", 1, r"classes\[0\]\.detectable': expected true or false"),
        ("id", "0", r"classes\[0\]\.id': expected an integer, got '0'"),
        ("id", True, r"classes\[0\]\.id': expected an integer, got True"),
        ("id", 255, r"classes\[0\]\.id': 255 is outside 0\.\.254"),
        ("name", "Traffic Sign", r"class name 'Traffic Sign' must start with a letter"),
        ("name", "", r"classes\[0\]\.name': expected a non-empty string"),
        ("colour", [1, 2, 3], r"classes\[0\]': unknown key\(s\) colour"),
    ],
)
def test_bad_class_fields(tmp_path: Path, key: str, value: object, pattern: str) -> None:
    t = _taxonomy()
    t["classes"][0][key] = value
    _raises(_write(tmp_path, t), pattern)


def test_missing_class_field(tmp_path: Path) -> None:
    t = _taxonomy()
    del t["classes"][1]["smoothing_alpha"]
    _raises(_write(tmp_path, t), r"key 'classes\[1\]': missing smoothing_alpha")


def test_classes_must_be_a_non_empty_list(tmp_path: Path) -> None:
    t = _taxonomy()
    t["classes"] = []
    _raises(_write(tmp_path, t), r"key 'classes': expected a non-empty list of classes")


@pytest.mark.parametrize(
    ("uid", "pattern"),
    [(2, r"unlabeled\.id': 2 is outside 3\.\.255"), (256, r"256 is outside 3\.\.255")],
)
def test_unlabeled_id_range(tmp_path: Path, uid: int, pattern: str) -> None:
    t = _taxonomy()
    t["unlabeled"]["id"] = uid
    _raises(_write(tmp_path, t), pattern)


def test_label_map_targets_unknown_fused_class(tmp_path: Path) -> None:
    lm = _label_map()
    lm["learning_map"][3] = "furniture"
    info = _raises(
        _write(tmp_path, label_map=lm),
        r"map_toy\.yaml: key 'learning_map\.3': 'box' maps to unknown fused class 'furniture'; "
        r"the fused classes are: ground, person, thing, unlabeled",
    )
    assert "Use one of these names" in str(info.value)


def test_label_map_target_must_be_a_name(tmp_path: Path) -> None:
    lm = _label_map()
    lm["learning_map"][3] = 2
    _raises(
        _write(tmp_path, label_map=lm), r"'learning_map\.3': 'box' maps to unknown fused class 2"
    )


def test_label_map_ids_must_match_labels(tmp_path: Path) -> None:
    lm = _label_map()
    del lm["learning_map"][3]
    lm["learning_map"][7] = "thing"
    _raises(
        _write(tmp_path, label_map=lm),
        r"key 'learning_map': must map exactly the ids of 'labels': ids without a target \[3\], "
        r"targets for ids not in 'labels' \[7\]",
    )


def test_label_map_duplicate_source_id(tmp_path: Path) -> None:
    path = _write(tmp_path)
    (tmp_path / "map_toy.yaml").write_text(
        "labels:\n  0: void\n  1: pedestrian\n  1: box\nlearning_map:\n  0: unlabeled\n"
        "  1: person\n",
        encoding="utf-8",
    )
    _raises(
        path,
        r"map_toy\.yaml: malformed YAML at line 4, column 3: "
        r"found duplicate key 1 \(first on line 3\)",
    )


def test_duplicate_key_in_taxonomy(tmp_path: Path) -> None:
    path = _write(tmp_path)
    text = path.read_text(encoding="utf-8")
    path.write_text(text + "name: again\n", encoding="utf-8")
    _raises(
        path, r"taxonomy\.yaml: malformed YAML at line \d+, column 1: found duplicate key 'name'"
    )


@pytest.mark.parametrize(
    ("labels", "pattern"),
    [
        ({-1: "neg", 0: "void"}, r"key 'labels\.-1': -1 is outside 0\.\.65535"),
        ({70000: "big", 0: "void"}, r"key 'labels\.70000': 70000 is outside 0\.\.65535"),
        ({"a": "letter", 0: "void"}, r"key 'labels\.a': expected an integer, got 'a'"),
        ({}, r"key 'labels': is empty"),
        ({0: "void", 1: "void"}, r"source class names repeat: \['void'\]"),
        ({0: "void", 1: ""}, r"key 'labels\.1': expected a non-empty string"),
    ],
)
def test_bad_label_map_labels(tmp_path: Path, labels: dict[Any, str], pattern: str) -> None:
    lm = _label_map()
    lm["labels"] = labels
    lm["learning_map"] = dict.fromkeys(labels, "thing")
    _raises(_write(tmp_path, label_map=lm), pattern)


def test_label_map_source_must_match_its_taxonomy_entry(tmp_path: Path) -> None:
    lm = _label_map()
    lm["source"] = "coco"
    _raises(
        _write(tmp_path, label_map=lm),
        r"key 'source': says 'coco' but the taxonomy lists this file as 'toy'",
    )


def test_label_map_unknown_key(tmp_path: Path) -> None:
    lm = _label_map()
    lm["color_map"] = {0: [0, 0, 0]}
    _raises(_write(tmp_path, label_map=lm), r"map_toy\.yaml: key '\(top level\)': unknown key")


def test_bad_aliases(tmp_path: Path) -> None:
    lm = _label_map()
    lm["aliases"] = {"human": 9}
    _raises(_write(tmp_path, label_map=lm), r"key 'aliases\.human': source id 9 is not in")
    lm["aliases"] = {"box": 1}
    _raises(_write(tmp_path, label_map=lm), r"'aliases\.box': is already the name of source id 3")


def test_bad_train_map(tmp_path: Path) -> None:
    lm = _label_map()
    lm["train_map"] = {0: 0, 5: 1}
    _raises(_write(tmp_path, label_map=lm), r"key 'train_map\.5': is not an id of 'labels'")
    lm["train_map"] = {0: "car"}
    _raises(_write(tmp_path, label_map=lm), r"key 'train_map\.0': expected an integer")


def test_label_maps_entry_must_be_a_file_name(tmp_path: Path) -> None:
    t = _taxonomy()
    t["label_maps"] = {"toy": None}
    _raises(_write(tmp_path, t), r"key 'label_maps\.toy': expected a non-empty string")
    t["label_maps"] = ["map_toy.yaml"]
    _raises(_write(tmp_path, t), r"key 'label_maps': expected a mapping, got list")
