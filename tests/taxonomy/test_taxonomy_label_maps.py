"""The bundled label maps: counts, specific mappings and vectorized lookups."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml
from hypothesis import given, settings
from hypothesis import strategies as st

from semfuse_cli.taxonomy import BUNDLED_TAXONOMY, LabelMap, TaxonomyError, load_taxonomy

TAX = load_taxonomy()

# Fused ids, spelled out so the expectations read as data.
ROAD, SIDEWALK, BUILDING, BARRIER, POLE, SIGN, VEG, TERRAIN, SKY = range(9)
PERSON, BICYCLE, CAR, TRUCK, WATER, OBJECT = range(9, 15)
IGNORED = 255


def _fused(source: str, source_id: int) -> int:
    return int(TAX.label_map(source)(np.array([source_id]))[0])


def _vistas(name: str) -> int:
    vistas = TAX.label_map("mapillary_vistas")
    return _fused("mapillary_vistas", vistas.id_by_name(name))


@pytest.mark.parametrize(
    ("source", "count"),
    [
        ("semantickitti", 34),
        ("semantickitti_train", 20),
        ("mapillary_vistas", 66),
        ("coco", 80),
        ("coco_contiguous", 80),
        ("flir_adas", 17),
        ("hit_uav", 5),
        ("detection3", 3),
    ],
)
def test_number_of_source_classes(source: str, count: int) -> None:
    assert TAX.label_map(source).num_source_classes == count


def test_ids_are_as_the_source_datasets_number_them() -> None:
    assert sorted(TAX.label_map("mapillary_vistas").names) == list(range(66))
    assert sorted(TAX.label_map("coco_contiguous").names) == list(range(80))
    coco_ids = sorted(TAX.label_map("coco").names)
    assert coco_ids[0] == 1
    assert coco_ids[-1] == 90
    assert sorted(set(range(1, 91)) - set(coco_ids)) == [12, 26, 29, 30, 45, 66, 68, 69, 71, 83]
    assert sorted(TAX.label_map("semantickitti_train").names) == list(range(20))
    assert TAX.label_map("semantickitti").lut.shape == (260,)


@pytest.mark.parametrize(
    ("raw_id", "fused"),
    [
        (0, IGNORED),  # unlabeled
        (1, IGNORED),  # outlier
        (10, CAR),
        (13, TRUCK),  # bus
        (15, BICYCLE),  # motorcycle
        (31, PERSON),  # bicyclist
        (40, ROAD),
        (44, ROAD),  # parking
        (48, SIDEWALK),
        (49, TERRAIN),  # other-ground
        (51, BARRIER),  # fence
        (52, BUILDING),  # other-structure
        (60, ROAD),  # lane-marking
        (71, VEG),  # trunk
        (81, SIGN),
        (99, OBJECT),
        (252, CAR),  # moving-car
        (253, PERSON),  # moving-bicyclist
        (254, PERSON),  # moving-person
        (256, TRUCK),  # moving-on-rails
        (259, TRUCK),  # moving-other-vehicle
    ],
)
def test_semantickitti_raw_ids(raw_id: int, fused: int) -> None:
    assert _fused("semantickitti", raw_id) == fused


@pytest.mark.parametrize(
    ("train_id", "fused"),
    [(0, IGNORED), (1, CAR), (3, BICYCLE), (5, TRUCK), (7, PERSON), (12, TERRAIN), (19, SIGN)],
)
def test_semantickitti_training_ids(train_id: int, fused: int) -> None:
    assert _fused("semantickitti_train", train_id) == fused


def _bundled_yaml(name: str) -> dict[str, object]:
    data = yaml.safe_load((BUNDLED_TAXONOMY.parent / name).read_text(encoding="utf-8"))
    assert isinstance(data, dict)
    return data


def test_semantickitti_raw_and_training_maps_agree() -> None:
    """A raw id and its training id reach the same fused class, except where training
    drops the class to 0 (outlier, other-structure, other-object)."""
    train_map = _bundled_yaml("map_semantickitti.yaml")["train_map"]
    assert isinstance(train_map, dict)
    raw, train = TAX.label_map("semantickitti"), TAX.label_map("semantickitti_train")
    ids = np.array(sorted(train_map))
    tids = np.array([train_map[i] for i in ids])
    kept = tids != 0
    np.testing.assert_array_equal(raw(ids[kept]), train(tids[kept]))
    dropped = {raw.names[i] for i in ids[~kept].tolist()}
    assert dropped == {"unlabeled", "outlier", "other-structure", "other-object"}


def test_semantickitti_moving_classes_map_like_their_static_class() -> None:
    raw = TAX.label_map("semantickitti")
    moving = [i for i, n in raw.names.items() if n.startswith("moving-")]
    assert moving == list(range(252, 260))
    for i in moving:
        static = raw.id_by_name(raw.names[i].removeprefix("moving-"))
        assert _fused("semantickitti", i) == _fused("semantickitti", static), raw.names[i]


@pytest.mark.parametrize(
    ("name", "fused"),
    [
        ("Bicyclist", PERSON),
        ("Motorcyclist", PERSON),
        ("Person", PERSON),
        ("Curb", SIDEWALK),
        ("Crosswalk - Plain", ROAD),
        ("Lane Marking - General", ROAD),
        ("Wall", BARRIER),
        ("Bridge", BUILDING),
        ("Street Light", POLE),
        ("Traffic Sign (Front)", SIGN),
        ("Traffic Light", SIGN),
        ("Mountain", TERRAIN),
        ("Sky", SKY),
        ("Water", WATER),
        ("Bench", OBJECT),
        ("Motorcycle", BICYCLE),
        ("Car", CAR),
        ("Bus", TRUCK),
        ("On Rails", TRUCK),
        ("Ego Vehicle", IGNORED),
        ("Unlabeled", IGNORED),
    ],
)
def test_mapillary_vistas(name: str, fused: int) -> None:
    assert _vistas(name) == fused


def test_mapillary_vistas_order_and_machine_names() -> None:
    vistas = TAX.label_map("mapillary_vistas")
    assert vistas.names[0] == "Bird"
    assert vistas.names[20] == "Bicyclist"
    assert vistas.names[27] == "Sky"
    assert vistas.names[55] == "Car"
    assert vistas.names[65] == "Unlabeled"
    assert vistas.id_by_name("human--rider--bicyclist") == 20
    assert vistas.id_by_name("bicyclist") == 20  # case-insensitive fallback


@pytest.mark.parametrize(
    ("coco_id", "fused"),
    [
        (1, PERSON),
        (2, BICYCLE),
        (3, CAR),
        (4, BICYCLE),  # motorcycle
        (6, TRUCK),  # bus
        (7, TRUCK),  # train
        (8, TRUCK),
        (10, SIGN),  # traffic light
        (11, OBJECT),  # fire hydrant
        (13, SIGN),  # stop sign
        (15, OBJECT),  # bench
        (18, OBJECT),  # dog
        (64, VEG),  # potted plant
        (90, OBJECT),  # toothbrush
        (12, IGNORED),  # unused id
        (0, IGNORED),  # background in some detectors; not a COCO category
    ],
)
def test_coco(coco_id: int, fused: int) -> None:
    assert _fused("coco", coco_id) == fused


def test_coco_contiguous_is_coco_sorted_by_id() -> None:
    coco, contiguous = TAX.label_map("coco"), TAX.label_map("coco_contiguous")
    ids = sorted(coco.names)
    assert [coco.names[i] for i in ids] == [contiguous.names[k] for k in range(80)]
    np.testing.assert_array_equal(coco(np.array(ids)), contiguous(np.arange(80)))
    assert contiguous.names[2] == "car"
    assert _fused("coco_contiguous", 2) == CAR
    assert contiguous.names[79] == "toothbrush"


@pytest.mark.parametrize(
    ("name", "fused"),
    [
        ("person", PERSON),
        ("bike", BICYCLE),
        ("bicycle", BICYCLE),  # v1 spelling (alias)
        ("car", CAR),
        ("motor", BICYCLE),
        ("bus", TRUCK),
        ("train", TRUCK),
        ("truck", TRUCK),
        ("light", SIGN),
        ("hydrant", OBJECT),
        ("sign", SIGN),
        ("dog", OBJECT),
        ("skateboard", OBJECT),
        ("stroller", OBJECT),
        ("scooter", BICYCLE),
        ("other vehicle", TRUCK),
        ("other vehicle (v1)", TRUCK),
    ],
)
def test_flir_adas(name: str, fused: int) -> None:
    flir = TAX.label_map("flir_adas")
    assert _fused("flir_adas", flir.id_by_name(name)) == fused


def test_flir_adas_ids() -> None:
    flir = TAX.label_map("flir_adas")
    assert {flir.names[i] for i in (1, 2, 3, 4, 79)} == {
        "person",
        "bike",
        "car",
        "motor",
        "other vehicle",
    }
    assert flir.id_by_name("dog") == 17
    assert flir.id_by_name("dog (v1)") == 18
    assert flir.id_by_name("other vehicle (v1)") == 91


def test_hit_uav_and_detection3() -> None:
    hit = TAX.label_map("hit_uav")
    np.testing.assert_array_equal(hit(np.arange(5)), [PERSON, CAR, BICYCLE, TRUCK, IGNORED])
    assert hit.names == {0: "Person", 1: "Car", 2: "Bicycle", 3: "OtherVehicle", 4: "DontCare"}
    det = TAX.label_map("detection3")
    assert det.names == {0: "person", 1: "vehicle", 2: "bicycle"}
    np.testing.assert_array_equal(det(np.array([0, 1, 2])), [PERSON, CAR, BICYCLE])


def test_every_map_reaches_only_fused_ids() -> None:
    valid = set(range(TAX.num_classes)) | {TAX.unlabeled_id}
    for source in TAX.label_map_names():
        lut = TAX.label_map(source).lut
        assert lut.dtype == np.int32
        assert set(lut.tolist()) <= valid, source


def test_vectorized_mapping_keeps_shape_and_ignores_out_of_range() -> None:
    kitti = TAX.label_map("semantickitti")
    ids = np.array([[252, 254, 44], [49, -1, 100_000], [2, 260, 0]], dtype=np.int64)
    out = kitti(ids)
    assert out.dtype == np.uint8
    assert out.shape == (3, 3)
    # 2 is no SemanticKITTI id, -1 and 100000 are outside the table, 260 one past its end
    np.testing.assert_array_equal(
        out, [[CAR, PERSON, ROAD], [TERRAIN, IGNORED, IGNORED], [IGNORED, IGNORED, IGNORED]]
    )


@pytest.mark.parametrize("dtype", [np.uint8, np.uint16, np.uint32, np.uint64, np.int8, np.int32])
def test_mapping_accepts_every_integer_dtype(dtype: type[np.integer]) -> None:
    vistas = TAX.label_map("mapillary_vistas")
    ids = np.array([20, 55, 65, 127], dtype=dtype)
    np.testing.assert_array_equal(vistas(ids), [PERSON, CAR, IGNORED, IGNORED])


def test_mapping_scalars_lists_and_empty_input() -> None:
    coco = TAX.label_map("coco")
    scalar = coco(3)
    assert scalar.shape == ()
    assert int(scalar) == CAR
    np.testing.assert_array_equal(coco([1, 2, 3]), [PERSON, BICYCLE, CAR])
    empty = coco(np.zeros((0, 4), dtype=np.int64))
    assert empty.shape == (0, 4)
    assert empty.dtype == np.uint8
    assert coco([]).shape == (0,)


def test_mapping_rejects_non_integer_ids() -> None:
    with pytest.raises(TaxonomyError, match=r"source ids must be integers, got dtype float64"):
        TAX.label_map("coco")(np.array([1.0, 3.0]))


def test_id_by_name_unknown_lists_the_source_classes() -> None:
    with pytest.raises(TaxonomyError, match=r"no class named 'Bycicle'.*'Bicycle'.*'Bird'"):
        TAX.label_map("mapillary_vistas").id_by_name("Bycicle")


def test_source_names_and_ids_are_read_only() -> None:
    coco = TAX.label_map("coco")
    with pytest.raises(TypeError):
        coco.names[1] = "x"  # type: ignore[index]


@settings(max_examples=60, deadline=None)
@given(st.lists(st.integers(min_value=-(2**31), max_value=2**31 - 1), max_size=50))
def test_vectorized_mapping_equals_a_dictionary_lookup(ids: list[int]) -> None:
    kitti: LabelMap = TAX.label_map("semantickitti")
    table = {i: int(kitti.lut[i]) for i in kitti.names}
    expected = [table.get(i, IGNORED) for i in ids]
    np.testing.assert_array_equal(kitti(np.array(ids, dtype=np.int64)), expected)


def test_bundled_files_are_package_data() -> None:
    folder = BUNDLED_TAXONOMY.parent
    yaml_files = {p.name for p in folder.glob("*.yaml")}
    listed = _bundled_yaml("taxonomy.yaml")["label_maps"]
    assert isinstance(listed, dict)
    assert yaml_files == {"taxonomy.yaml", *listed.values()}
    # pyproject ships exactly `taxonomy/*.yaml`: no sub-folders may hold data.
    assert not [p for p in folder.rglob("*.yaml") if p.parent != folder]
    assert Path(BUNDLED_TAXONOMY).name == "taxonomy.yaml"
