"""The SemanticKITTI maps against the real labelled scan in ../shared/real."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml

from semfuse_cli.taxonomy import BUNDLED_TAXONOMY, load_taxonomy

REAL = Path(__file__).resolve().parents[2].parent / "shared" / "real" / "semantickitti_000000"

pytestmark = pytest.mark.real


def _load(name: str) -> dict[str, Any]:
    path = REAL / name
    if not path.exists():
        pytest.skip(f"real SemanticKITTI scan not available: {path} is missing")
    data = yaml.safe_load(path.read_text(encoding="utf-8"))
    assert isinstance(data, dict)
    return data


def test_ids_names_and_learning_map_agree_with_labels_yaml() -> None:
    real = _load("labels.yaml")
    tax = load_taxonomy()
    raw, train = tax.label_map("semantickitti"), tax.label_map("semantickitti_train")
    bundled = yaml.safe_load(
        (BUNDLED_TAXONOMY.parent / "map_semantickitti.yaml").read_text(encoding="utf-8")
    )
    train_map = bundled["train_map"]
    assert real["label_set"] == "semantickitti"
    assert len(real["labels"]) == 19
    for entry in real["labels"]:
        i = entry["id"]
        assert raw.names[i] == entry["name"], i
        assert train_map[i] == entry["train_id"], entry["name"]
        assert train.names[entry["train_id"]] == entry["train_name"], entry["name"]
    for moving, static in real["moving_to_static"].items():
        assert raw.names[moving] == f"moving-{raw.names[static]}"
        assert int(raw(moving)) == int(raw(static))


def test_scan_000000_fused_histogram() -> None:
    real = _load("labels.yaml")
    label_file = REAL / "000000.label"
    if not label_file.exists():
        pytest.skip(f"real SemanticKITTI scan not available: {label_file} is missing")
    tax = load_taxonomy()
    semantic = np.fromfile(label_file, dtype=np.uint32) & 0xFFFF
    assert semantic.shape == (real["num_points"],)
    fused = tax.label_map("semantickitti")(semantic)
    counts = np.bincount(fused, minlength=256)
    # Point counts of labels.yaml summed by hand over the raw ids of each fused class.
    expected = {
        "road": 20975 + 84,  # road, parking
        "sidewalk": 30092,
        "building": 2126 + 809,  # building, other-structure
        "barrier": 531,  # fence
        "pole": 413,
        "traffic_sign": 1112,
        "vegetation": 24514 + 3978,  # vegetation, trunk
        "terrain": 30925,
        "person": 23 + 138,  # person, moving-person
        "bicycle": 20,
        "car": 544 + 990,  # car, moving-car
        "other_object": 1652,
        "unlabeled": 4458 + 5,  # unlabeled, outlier
    }
    for name, n in expected.items():
        assert counts[tax.id_of(name)] == n, name
    for name in ("sky", "truck", "water"):
        assert counts[tax.id_of(name)] == 0, name
    assert sum(expected.values()) == real["num_points"]
