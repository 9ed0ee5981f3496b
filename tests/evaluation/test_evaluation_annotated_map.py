"""Annotated maps: voxel lookup (boundaries, negative coordinates), sidecars, label sets."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from evaluation_testdata import voxel_centres, write_ply
from hypothesis import given, settings
from hypothesis import strategies as st

from semfuse_cli.evaluation import (
    AnnotatedMap,
    EvaluationError,
    build_annotated_map,
    load_annotated_map,
)
from semfuse_cli.taxonomy import load_taxonomy

TAX = load_taxonomy()
ROAD, CAR, TERRAIN, OBJ = (TAX.id_of(n) for n in ("road", "car", "terrain", "other_object"))
INDICES = np.array([[0, 0, 0], [-1, 0, 0], [-1, -1, -1], [1, 0, 0], [3, -2, 5]])
LABELS = np.array([0, 1, 2, 3, 4], dtype=np.uint8)  # fused ids, one per voxel


def _map(voxel_size: float = 0.25, origin: tuple[float, float, float] = (0, 0, 0)) -> AnnotatedMap:
    centres = voxel_centres(INDICES, voxel_size) + np.asarray(origin, dtype=np.float32)
    return build_annotated_map(centres, LABELS, voxel_size, origin=origin)


def test_lookup_on_voxel_boundaries_and_negative_coordinates() -> None:
    amap = _map()
    points = np.array(
        [
            [0.0, 0.0, 0.0],  # lower corner belongs to voxel (0, 0, 0)
            [0.2499999, 0.2499999, 0.2499999],  # still voxel 0
            [0.25, 0.0, 0.0],  # upper boundary is the next voxel: (1, 0, 0)
            [-0.25, 0.0, 0.0],  # exactly on -0.25: voxel -1
            [-1e-7, 0.0, 0.0],  # just below 0: voxel -1
            [-1e-7, -1e-7, -1e-7],  # (-1, -1, -1)
            [-0.2500001, 0.0, 0.0],  # voxel -2: outside
            [0.875, -0.5, 1.25],  # (3, -2, 5) exactly on its lower corner
            [0.0, -0.0, 0.0],  # negative zero is voxel 0
            [np.nan, 0.0, 0.0],  # not finite: outside
            [1e12, 0.0, 0.0],  # far beyond the packable range: outside
        ],
        dtype=np.float32,
    )
    got = amap.lookup(points)
    np.testing.assert_array_equal(
        got.inside, [True, True, True, True, True, True, False, True, True, False, False]
    )
    np.testing.assert_array_equal(got.labels, [0, 0, 3, 1, 1, 2, 255, 4, 0, 255, 255])


def test_lookup_with_origin() -> None:
    amap = _map(origin=(0.1, 0.0, 0.0))
    got = amap.lookup(np.array([[0.1, 0.0, 0.0], [0.0999, 0.0, 0.0], [0.36, 0.1, 0.1]]))
    np.testing.assert_array_equal(got.labels, [0, 1, 3])


def test_map_properties() -> None:
    amap = _map()
    assert amap.num_voxels == 5
    assert amap.num_classes == 15 and amap.unlabeled_id == 255
    assert sorted(map(tuple, amap.indices.tolist())) == sorted(map(tuple, INDICES.tolist()))
    np.testing.assert_array_equal(amap.class_voxel_counts()[:5], [1, 1, 1, 1, 1])
    assert amap.class_voxel_counts().shape == (15,)


def test_duplicate_points_with_one_label_merge() -> None:
    centres = np.array([[0.1, 0.1, 0.1], [0.2, 0.2, 0.2], [0.6, 0.1, 0.1]])
    amap = build_annotated_map(centres, [CAR, CAR, ROAD], 0.25)
    assert amap.num_voxels == 2
    np.testing.assert_array_equal(amap.lookup(centres).labels, [CAR, CAR, ROAD])


def test_empty_map_has_everything_outside() -> None:
    amap = build_annotated_map(np.zeros((0, 3)), np.zeros(0, np.uint8), 0.25)
    got = amap.lookup(np.zeros((2, 3)))
    assert not got.inside.any()
    np.testing.assert_array_equal(got.labels, [255, 255])


@settings(max_examples=60, deadline=None)
@given(
    # x and y over millions of voxels; z within the 16 bits the map's keys give it.
    idx=st.tuples(
        st.integers(-3_000_000, 3_000_000),
        st.integers(-3_000_000, 3_000_000),
        st.integers(-32_000, 32_000),
    ),
    frac=st.lists(st.floats(0.001, 0.999), min_size=3, max_size=3),
    size=st.sampled_from([0.05, 0.1, 0.25, 0.3, 2.0]),
)
def test_any_point_inside_a_voxel_finds_it(
    idx: tuple[int, int, int], frac: list[float], size: float
) -> None:
    cell = np.array([idx])
    amap = build_annotated_map((cell + 0.5) * size, [OBJ], size)
    point = (cell + np.array(frac)) * size
    neighbour = (cell + np.array(frac) + np.array([1.0, 0.0, 0.0])) * size
    got = amap.lookup(np.vstack([point, neighbour]))
    np.testing.assert_array_equal(got.inside, [True, False])
    assert int(got.labels[0]) == OBJ


def test_positions_outside_the_key_range_are_an_error_and_points_there_outside() -> None:
    with pytest.raises(EvaluationError, match=r"1 voxel positions are non-finite or outside"):
        build_annotated_map([[0.1, 0.1, 9000.0]], [OBJ], 0.25)  # z voxel 36000 > 32767
    amap = build_annotated_map([[0.1, 0.1, 8000.1]], [OBJ], 0.25)  # z voxel 32000
    got = amap.lookup(np.array([[0.1, 0.1, 8000.1], [0.1, 0.1, 9000.0]]))
    np.testing.assert_array_equal(got.inside, [True, False])


# --- loading ----------------------------------------------------------------------------


def _write_map(
    folder: Path,
    labels: list[int],
    *,
    name: str = "gt.ply",
    sidecar: str | None = None,
    comments: tuple[str, ...] = (),
    label_dtype: type = np.uint16,
) -> Path:
    n = len(labels)
    centres = voxel_centres(np.stack([np.arange(n), np.zeros(n), np.zeros(n)], 1), 0.25)
    path = write_ply(
        folder / name,
        {
            "x": centres[:, 0],
            "y": centres[:, 1],
            "z": centres[:, 2],
            "label": np.array(labels, dtype=label_dtype),
        },
        comments=comments,
    )
    if sidecar is not None:
        path.with_suffix(".yaml").write_text(sidecar, encoding="utf-8")
    return path


def test_semantickitti_sidecar(tmp_path: Path) -> None:
    # SemanticKITTI raw ids: road, car, unlabeled, moving-car, outlier, terrain
    path = _write_map(
        tmp_path, [40, 10, 0, 252, 1, 72], sidecar="voxel_size: 0.25\nlabel_set: semantickitti\n"
    )
    amap = load_annotated_map(path)
    assert amap.label_set == "semantickitti" and amap.voxel_size == 0.25
    assert amap.voxel_size_source == "sidecar" and amap.sidecar == path.with_suffix(".yaml")
    assert amap.path == path
    x = (np.arange(6) + 0.5) * 0.25
    got = amap.lookup(np.stack([x, np.full(6, 0.1), np.full(6, 0.1)], 1))
    np.testing.assert_array_equal(got.labels, [ROAD, CAR, 255, CAR, 255, TERRAIN])


def test_fused_label_set_from_argument(tmp_path: Path) -> None:
    path = _write_map(tmp_path, [14, 200, 255, 0], label_dtype=np.uint8)
    amap = load_annotated_map(path, voxel_size=0.25, label_set="fused")
    assert amap.voxel_size_source == "argument"
    np.testing.assert_array_equal(np.sort(amap.labels), [0, 14, 255, 255])


def test_argument_overrides_sidecar_and_ignore_ids(tmp_path: Path) -> None:
    side = "voxel_size: 0.5\nlabel_set: fused\nignore_ids: [3]\nvoxel_origin: [0.0, 0.0, 0.0]\n"
    path = _write_map(tmp_path, [3, 4, 5], sidecar=side, label_dtype=np.uint8)
    amap = load_annotated_map(path, voxel_size=0.25)
    assert amap.voxel_size == 0.25 and amap.voxel_size_source == "argument"
    np.testing.assert_array_equal(amap.labels, [255, 4, 5])  # id 3 ignored by the sidecar


def test_voxel_origin_from_sidecar(tmp_path: Path) -> None:
    path = _write_map(
        tmp_path, [5], sidecar="voxel_size: 1.0\nlabel_set: fused\nvoxel_origin: [0.1, -0.5, 0]\n"
    )
    amap = load_annotated_map(path)
    np.testing.assert_allclose(amap.origin, [0.1, -0.5, 0.0])
    got = amap.lookup(np.array([[0.1, -0.5, 0.0], [0.09, 0.0, 0.0]]))
    np.testing.assert_array_equal(got.labels, [5, 255])


def test_labels_yaml_in_the_folder(tmp_path: Path) -> None:
    path = _write_map(tmp_path, [40], name="annotated.ply")
    (tmp_path / "labels.yaml").write_text(
        "label_set: semantickitti\nvoxel_size: 0.25\nmap_file: annotated.ply\nnum_voxels: 1\n"
    )
    amap = load_annotated_map(path)
    assert amap.sidecar == tmp_path / "labels.yaml"
    assert amap.labels.tolist() == [ROAD]


def test_stem_sidecar_wins_over_labels_yaml(tmp_path: Path) -> None:
    path = _write_map(tmp_path, [40], sidecar="label_set: semantickitti\nvoxel_size: 0.25\n")
    (tmp_path / "labels.yaml").write_text("label_set: fused\nvoxel_size: 9.0\n")
    assert load_annotated_map(path).voxel_size == 0.25


def test_labels_yaml_of_another_map_is_not_used(tmp_path: Path) -> None:
    path = _write_map(tmp_path, [40])
    (tmp_path / "labels.yaml").write_text(
        "label_set: semantickitti\nvoxel_size: 0.25\nmap_file: other.ply\n"
    )
    with pytest.raises(EvaluationError, match="the label set is not given"):
        load_annotated_map(path)
    assert load_annotated_map(path, 0.25, "semantickitti").sidecar is None


def test_voxel_size_from_ply_comment(tmp_path: Path) -> None:
    path = _write_map(tmp_path, [40], comments=("voxel_size 0.25",))
    amap = load_annotated_map(path, label_set="semantickitti")
    assert amap.voxel_size == 0.25 and amap.voxel_size_source == "ply_comment"


def test_explicit_sidecar(tmp_path: Path) -> None:
    path = _write_map(tmp_path, [40])
    side = tmp_path / "meta.yml"
    side.write_text("label_set: semantickitti\nvoxel_size: 0.25\n")
    assert load_annotated_map(path, sidecar=side).labels.tolist() == [ROAD]


def test_integral_float_labels_are_accepted(tmp_path: Path) -> None:
    path = _write_map(tmp_path, [40, 10], label_dtype=np.float32)
    assert sorted(load_annotated_map(path, 0.25, "semantickitti").labels.tolist()) == [ROAD, CAR]


# --- errors -----------------------------------------------------------------------------


def test_missing_file(tmp_path: Path) -> None:
    with pytest.raises(EvaluationError, match=r"annotated map .*gt\.ply does not exist"):
        load_annotated_map(tmp_path / "gt.ply", 0.25, "fused")


def test_no_label_property(tmp_path: Path) -> None:
    path = write_ply(
        tmp_path / "gt.ply",
        {
            "x": np.zeros(1, np.float32),
            "y": np.zeros(1, np.float32),
            "z": np.zeros(1, np.float32),
            "class": np.zeros(1, np.uint8),
        },
    )
    with pytest.raises(
        EvaluationError, match=r"has no 'label' vertex property \(it has: x, y, z, class\)"
    ):
        load_annotated_map(path, 0.25, "fused")


def test_unknown_label_set(tmp_path: Path) -> None:
    path = _write_map(tmp_path, [40])
    with pytest.raises(
        EvaluationError, match=r"unknown label set 'kitti'; known: fused, semantickitti"
    ):
        load_annotated_map(path, 0.25, "kitti")


def test_voxel_size_missing_everywhere(tmp_path: Path) -> None:
    path = _write_map(tmp_path, [40], sidecar="label_set: semantickitti\n")
    with pytest.raises(
        EvaluationError, match=r"voxel size is not given \(sidecar .*gt\.yaml has no voxel_size"
    ):
        load_annotated_map(path)
    (tmp_path / "bare").mkdir()
    bare = _write_map(tmp_path / "bare", [40])
    with pytest.raises(EvaluationError, match=r"no sidecar found.*--voxel-size"):
        load_annotated_map(bare, label_set="semantickitti")


def test_conflicting_voxels_hint_at_the_voxel_size(tmp_path: Path) -> None:
    path = _write_map(tmp_path, [40, 10])  # neighbours at 0.25 m collide in 1 m voxels
    with pytest.raises(
        EvaluationError,
        match=r"1 voxels hold several points with different labels \(first: voxel \[0, 0, 0\]"
        r".*voxel size is probably wrong",
    ):
        load_annotated_map(path, 1.0, "semantickitti")


@pytest.mark.parametrize(
    ("sidecar", "match"),
    [
        ("voxel_size: [0.25\n", "is not valid YAML"),
        ("- 0.25\n", "must be a YAML mapping"),
        (
            "voxel_size: -1\nlabel_set: fused\n",
            "voxel_size must be a positive number of metres, got -1",
        ),
        ("voxel_size: true\nlabel_set: fused\n", "voxel_size must be a positive number"),
        ("voxel_size: 0.25\nlabel_set: 3\n", "label_set must be a name"),
        (
            "voxel_size: 0.25\nlabel_set: fused\nvoxel_origin: [0, 0]\n",
            "voxel_origin must be a list of 3 numbers",
        ),
        (
            "voxel_size: 0.25\nlabel_set: fused\nignore_ids: zero\n",
            "ignore_ids must be a list of integer",
        ),
    ],
)
def test_bad_sidecars(tmp_path: Path, sidecar: str, match: str) -> None:
    path = _write_map(tmp_path, [1], sidecar=sidecar)
    with pytest.raises(EvaluationError, match=match):
        load_annotated_map(path)


def test_explicit_sidecar_missing(tmp_path: Path) -> None:
    path = _write_map(tmp_path, [1])
    with pytest.raises(
        EvaluationError, match=r"sidecar .*none\.yaml of annotated map .* does not exist"
    ):
        load_annotated_map(path, sidecar=tmp_path / "none.yaml")


def test_non_integer_labels(tmp_path: Path) -> None:
    path = _write_map(tmp_path, [1], label_dtype=np.float32)
    path.write_bytes(path.read_bytes()[:-4] + np.float32(1.5).tobytes())
    with pytest.raises(EvaluationError, match="must hold integer ids, got non-integer float32"):
        load_annotated_map(path, 0.25, "fused")


@pytest.mark.parametrize(
    ("call", "match"),
    [
        (
            lambda: build_annotated_map(np.zeros((2, 3)), [1], 0.25),
            r"positions must be \(M, 3\) and labels \(M,\)",
        ),
        (
            lambda: build_annotated_map(np.full((1, 3), np.inf), [1], 0.25),
            "1 voxel positions are non-finite",
        ),
        (
            lambda: build_annotated_map(np.zeros((1, 3)), [1], 0.0),
            "voxel_size must be a positive number",
        ),
        (
            lambda: build_annotated_map(np.zeros((1, 3)), [1], 0.25, origin=(0, 0)),
            "voxel_origin must be 3 finite numbers",
        ),
        (lambda: _map().lookup(np.zeros((4, 2))), r"points must have shape \(N, 3\), got \(4, 2\)"),
    ],
)
def test_build_and_lookup_errors(call: object, match: str) -> None:
    assert callable(call)
    with pytest.raises(EvaluationError, match=match):
        call()
