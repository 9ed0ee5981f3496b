"""The bundled fused class set: ids, names, colours, flags and lookups."""

from __future__ import annotations

import numpy as np
import pytest

from semfuse_cli.errors import SemfuseError
from semfuse_cli.taxonomy import ClassInfo, LabelMap, Taxonomy, TaxonomyError, load_taxonomy

EXPECTED_NAMES = (
    "road",
    "sidewalk",
    "building",
    "barrier",
    "pole",
    "traffic_sign",
    "vegetation",
    "terrain",
    "sky",
    "person",
    "bicycle",
    "car",
    "truck",
    "water",
    "other_object",
)


def test_bundled_class_set_is_the_fixed_15_classes() -> None:
    tax = load_taxonomy()
    assert tax.num_classes == 15
    assert tax.names == EXPECTED_NAMES
    assert [c.id for c in tax.classes] == list(range(15))
    assert tax.unlabeled_id == 255
    assert tax.unlabeled_name == "unlabeled"
    assert tax.name == "semfuse-fused-15"


def test_default_taxonomy_is_cached() -> None:
    assert load_taxonomy() is load_taxonomy(None)


def test_colors_are_distinct_rgb_and_unlabeled_is_black() -> None:
    tax = load_taxonomy()
    colors = tax.colors
    assert colors.shape == (15, 3)
    assert colors.dtype == np.uint8
    assert len({tuple(c) for c in colors.tolist()}) == 15
    assert tax.colors[tax.id_of("road")].tolist() == [128, 64, 128]
    assert tax.colors[tax.id_of("car")].tolist() == [0, 0, 142]
    lut = tax.color_lut()
    assert lut.shape == (256, 3)
    assert lut.dtype == np.uint8
    np.testing.assert_array_equal(lut[:15], colors)
    assert lut[255].tolist() == [0, 0, 0]
    assert not lut[15:].any()  # ids that are no class are black too


def test_dynamic_mask_and_smoothing_alpha() -> None:
    tax = load_taxonomy()
    dyn = tax.dynamic_mask
    assert dyn.dtype == np.bool_
    assert dyn.shape == (15,)
    assert [tax.names[i] for i in np.flatnonzero(dyn)] == ["person", "bicycle", "car", "truck"]
    alpha = tax.smoothing_alpha
    assert alpha.dtype == np.float32
    assert alpha.shape == (15,)
    # Eq. 4: dynamic objects are smoothed less (larger alpha) than static structure.
    np.testing.assert_allclose(alpha[dyn], 0.8)
    np.testing.assert_allclose(alpha[~dyn], 0.3)


def test_detectable_classes_match_the_detection_label_set() -> None:
    tax = load_taxonomy()
    detectable = {tax.names[i] for i in np.flatnonzero(tax.detectable_mask)}
    assert detectable == {"person", "bicycle", "car"}
    det = tax.label_map("detection3")
    np.testing.assert_array_equal(det(np.array([0, 1, 2])), [9, 11, 10])
    assert set(det(np.array([0, 1, 2])).tolist()) == {tax.id_of(n) for n in detectable}


def test_id_of_and_name_of() -> None:
    tax = load_taxonomy()
    assert tax.id_of("road") == 0
    assert tax.id_of("person") == 9
    assert tax.id_of("other_object") == 14
    assert tax.id_of("unlabeled") == 255
    assert tax.name_of(11) == "car"
    assert tax.name_of(255) == "unlabeled"


def test_id_of_unknown_name_lists_the_classes() -> None:
    tax = load_taxonomy()
    with pytest.raises(TaxonomyError, match=r"unknown fused class 'pedestrian'.*road, sidewalk"):
        tax.id_of("pedestrian")
    with pytest.raises(TaxonomyError, match=r"Did you mean 'vegetation'"):
        tax.id_of("vegetaton")


def test_name_of_unknown_id() -> None:
    with pytest.raises(TaxonomyError, match=r"unknown fused class id 20.*ids 0\.\.14 and 255"):
        load_taxonomy().name_of(20)


def test_taxonomy_error_is_a_semfuse_error() -> None:
    assert issubclass(TaxonomyError, SemfuseError)


def test_colorize_maps_labels_to_rgb() -> None:
    tax = load_taxonomy()
    labels = np.array([[0, 9], [255, 300]], dtype=np.int64)
    rgb = tax.colorize(labels)
    assert rgb.shape == (2, 2, 3)
    assert rgb.dtype == np.uint8
    assert rgb[0, 0].tolist() == [128, 64, 128]
    assert rgb[0, 1].tolist() == [220, 20, 60]
    assert rgb[1, 0].tolist() == [0, 0, 0]
    assert rgb[1, 1].tolist() == [0, 0, 0]  # out of range -> unlabeled colour
    assert tax.colorize(np.zeros((0,), dtype=np.uint8)).shape == (0, 3)
    with pytest.raises(TaxonomyError, match="labels must be integers"):
        tax.colorize(np.array([0.5]))


def test_label_map_names_and_unknown_source() -> None:
    tax = load_taxonomy()
    assert tax.label_map_names() == (
        "semantickitti",
        "semantickitti_train",
        "mapillary_vistas",
        "coco",
        "coco_contiguous",
        "flir_adas",
        "hit_uav",
        "cityscapes",
        "coco_detection",
        "detection3",
    )
    with pytest.raises(TaxonomyError, match=r"no label map 'kitti'.*Available: semantickitti"):
        tax.label_map("kitti")


def test_arrays_handed_out_cannot_corrupt_the_cached_taxonomy() -> None:
    tax = load_taxonomy()
    tax.colors[0] = 0
    tax.smoothing_alpha[:] = 0.0
    assert tax.colors[0].tolist() == [128, 64, 128]
    assert tax.smoothing_alpha[0] == pytest.approx(0.3)
    lut = tax.label_map("semantickitti").lut
    with pytest.raises(ValueError, match="read-only"):
        lut[0] = 3


def _classes(n: int) -> tuple[ClassInfo, ...]:
    return tuple(ClassInfo(i, f"c{i}", (i, 0, 0), False, 0.5) for i in range(n))


def test_direct_construction_checks_invariants() -> None:
    tax = Taxonomy(classes=_classes(3), unlabeled_id=255)
    assert tax.num_classes == 3
    with pytest.raises(TaxonomyError, match=r"class ids must be 0\.\.C-1 in order"):
        Taxonomy(classes=(_classes(3)[0], _classes(3)[2]))
    with pytest.raises(TaxonomyError, match=r"unlabeled_id 2 must lie in 3\.\.255"):
        Taxonomy(classes=_classes(3), unlabeled_id=2)
    dup = (*_classes(2), ClassInfo(2, "c0", (9, 9, 9), False, 0.5))
    with pytest.raises(TaxonomyError, match="class names repeat"):
        Taxonomy(classes=dup)


def test_direct_label_map_construction_checks_lut() -> None:
    with pytest.raises(TaxonomyError, match="lut must be a non-empty 1-D integer array"):
        LabelMap("x", {}, np.zeros((2, 2), dtype=np.int32))
    with pytest.raises(TaxonomyError, match=r"lut values must be fused ids in 0\.\.255"):
        LabelMap("x", {0: "a"}, np.array([300], dtype=np.int32))
    with pytest.raises(TaxonomyError, match="unlabeled_id 256 is outside"):
        LabelMap("x", {0: "a"}, np.array([0], dtype=np.int32), unlabeled_id=256)
