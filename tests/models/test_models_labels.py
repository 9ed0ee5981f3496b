"""Model classes to fused classes: summed probabilities, dropped classes, renormalization."""

from __future__ import annotations

import numpy as np
import pytest

from semfuse_cli.models import DecoderError
from semfuse_cli.models.labels import class_mapping
from semfuse_cli.models.manifest import LabelMapSpec
from semfuse_cli.taxonomy import load_taxonomy

TAX = load_taxonomy()
ROAD, CAR, PERSON = TAX.id_of("road"), TAX.id_of("car"), TAX.id_of("person")


def test_probabilities_sum_per_fused_class_and_renormalize_without_unlabeled() -> None:
    # model classes: 0 road, 1 car, 2 car (e.g. van), 3 unlabeled, 4 not in the table
    mapping = class_mapping(
        LabelMapSpec(None, {0: "road", 1: "car", 2: "car", 3: "unlabeled"}, 5), TAX
    )
    probs = np.array([0.1, 0.2, 0.3, 0.25, 0.15], np.float32).reshape(5, 1, 1)
    fused = mapping.map_probabilities(probs)
    assert fused.shape == (1, 1, TAX.num_classes)
    # kept mass 0.6: road 0.1 / 0.6, car 0.5 / 0.6
    assert fused[0, 0, ROAD] == pytest.approx(1 / 6)
    assert fused[0, 0, CAR] == pytest.approx(5 / 6)
    assert fused.sum() == pytest.approx(1.0)
    assert mapping.fused_ids == (ROAD, CAR)


def test_all_mass_on_dropped_classes_gives_uniform() -> None:
    mapping = class_mapping(LabelMapSpec(None, {0: "road", 1: "unlabeled"}, None), TAX)
    fused = mapping.map_point_probabilities(np.array([[0.0, 1.0]], np.float32))
    np.testing.assert_allclose(fused, np.full((1, TAX.num_classes), 1 / TAX.num_classes))


def test_label_maps_become_confidence_vectors() -> None:
    mapping = class_mapping(LabelMapSpec(None, {0: "road", 1: "car", 2: "unlabeled"}, None), TAX)
    scores = mapping.map_labels(np.array([[0, 1, 2]]), confidence=0.86)
    c = TAX.num_classes
    assert scores[0, 0, ROAD] == pytest.approx(0.86)
    assert scores[0, 0, CAR] == pytest.approx(0.14 / (c - 1))
    assert scores[0, 1, CAR] == pytest.approx(0.86)
    np.testing.assert_allclose(scores[0, 2:], 1 / c)  # unlabeled
    np.testing.assert_allclose(scores.sum(axis=-1), 1.0, rtol=1e-6)
    # a class the table does not map is an error, not a silent drop
    with pytest.raises(DecoderError, match=r"outputs 8 classes but label map 'inline' covers 3"):
        mapping.map_labels(np.array([[0, 7]]), confidence=0.86)


def test_taxonomy_label_map_and_class_ids() -> None:
    mapping = class_mapping(LabelMapSpec("coco_contiguous", None, None), TAX)
    assert mapping.num_model_classes == 80
    ids = mapping.map_class_ids(np.array([0, 2, 7, 13, 99, -1]))
    # person, car, truck -> truck, bench -> other_object, out of range -> unlabeled
    assert ids.tolist() == [
        PERSON,
        CAR,
        TAX.id_of("truck"),
        TAX.id_of("other_object"),
        TAX.unlabeled_id,
        TAX.unlabeled_id,
    ]
    with pytest.raises(
        DecoderError, match="outputs 81 classes but label map 'coco_contiguous' covers 80"
    ):
        mapping.map_probabilities(np.full((81, 1, 1), 1 / 81, np.float32))
