"""Labeled PLY clouds: exact round trips, hand-computed bytes, foreign encodings, errors."""

from __future__ import annotations

import struct
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from numpy.typing import NDArray

from semfuse_cli.export import (
    ExportFileError,
    ExportInputError,
    PlyFormatError,
    read_labeled_cloud,
    read_ply,
    read_ply_header,
    write_labeled_cloud,
)
from semfuse_cli.taxonomy import load_taxonomy

TAX = load_taxonomy()


@dataclass(frozen=True)
class _Cloud:
    xyz: NDArray[np.float32]
    labels: NDArray[np.uint8]
    colors: NDArray[np.uint8]
    scores: NDArray[np.float32]
    in_fov: NDArray[np.bool_]
    extra: dict[str, NDArray[np.generic]] | None = None
    class_names: list[str] | None = None
    comments: tuple[str, ...] = ()


def _cloud(n: int, seed: int = 0) -> _Cloud:
    rng = np.random.default_rng(seed)
    scores = rng.random((n, TAX.num_classes)).astype(np.float32)
    labels = np.argmax(scores, axis=1).astype(np.uint8)
    labels[::7] = TAX.unlabeled_id
    return _Cloud(
        xyz=rng.normal(scale=20.0, size=(n, 3)).astype(np.float32),
        labels=labels,
        colors=rng.integers(0, 256, (n, 3), dtype=np.uint8),
        scores=scores,
        in_fov=rng.random(n) < 0.4,
    )


@pytest.mark.parametrize("n", [1000, 20000])  # 20000: several blocks of interleaved records
def test_round_trip_of_every_property_is_exact(tmp_path: Path, n: int) -> None:
    c = _cloud(n)
    rng = np.random.default_rng(1)
    extra: dict[str, NDArray[np.generic]] = {
        "label_lidar": rng.integers(0, 256, n, dtype=np.uint8),
        "label_image": rng.integers(0, 256, n, dtype=np.uint8),
        "range": rng.random(n).astype(np.float32) * 100,
        "entropy": rng.random(n),  # float64 -> double
        "modalities": rng.integers(0, 8, n, dtype=np.uint8),
        "ring": rng.integers(0, 128, n, dtype=np.uint16),
        "offset": rng.integers(-30000, 30000, n, dtype=np.int16),
        "t_us": rng.integers(-(2**31), 2**31 - 1, n, dtype=np.int32),
        "id": rng.integers(0, 2**32 - 1, n, dtype=np.uint32),
        "small": rng.integers(-128, 127, n, dtype=np.int8),
        "moving": rng.random(n) < 0.5,
        "count": rng.integers(0, 1000, n),  # int64 that fits -> int
    }
    path = write_labeled_cloud(
        tmp_path / "scan.ply",
        c.xyz,
        c.labels,
        c.colors,
        scores=c.scores,
        in_fov=c.in_fov,
        extra=extra,
        comments=["stamp_ns 1700000000123456789", "frame_id os_sensor"],
    )
    props = read_ply(path)
    expected_names = ["x", "y", "z", "red", "green", "blue", "label", "in_fov"]
    expected_names += [f"score_{n}" for n in TAX.names] + list(extra)
    assert list(props) == expected_names
    for axis, name in enumerate("xyz"):
        assert props[name].dtype == np.float32
        np.testing.assert_array_equal(props[name], c.xyz[:, axis])
    for axis, name in enumerate(("red", "green", "blue")):
        np.testing.assert_array_equal(props[name], c.colors[:, axis])
    np.testing.assert_array_equal(props["label"], c.labels)
    np.testing.assert_array_equal(props["in_fov"], c.in_fov.astype(np.uint8))
    for i, name in enumerate(TAX.names):
        np.testing.assert_array_equal(props[f"score_{name}"], c.scores[:, i])
    for name, values in extra.items():
        np.testing.assert_array_equal(props[name], values)
    assert props["entropy"].dtype == np.float64
    assert props["moving"].dtype == np.uint8
    assert props["count"].dtype == np.int32
    assert props["t_us"].dtype == np.int32 and props["id"].dtype == np.uint32

    cloud = read_labeled_cloud(path)
    assert cloud.num_points == n
    np.testing.assert_array_equal(cloud.xyz, c.xyz)
    assert cloud.colors is not None and cloud.labels is not None
    np.testing.assert_array_equal(cloud.colors, c.colors)
    np.testing.assert_array_equal(cloud.labels, c.labels)
    assert cloud.scores is not None and cloud.scores.dtype == np.float32
    np.testing.assert_array_equal(cloud.scores, c.scores)
    assert cloud.class_names == TAX.names
    assert cloud.in_fov is not None and cloud.in_fov.dtype == np.bool_
    np.testing.assert_array_equal(cloud.in_fov, c.in_fov)
    assert list(cloud.extra) == list(extra)
    assert cloud.comments == (
        "semfuse labeled scan",
        "stamp_ns 1700000000123456789",
        "frame_id os_sensor",
    )


def test_header_and_bytes_are_as_computed_by_hand(tmp_path: Path) -> None:
    xyz = np.array([[1.0, -2.0, 3.5], [0.25, 0.0, -1.0]], dtype=np.float32)
    labels = np.array([1, 255], dtype=np.uint8)
    colors = np.array([[10, 20, 30], [0, 0, 0]], dtype=np.uint8)
    scores = np.array([[0.25, 0.75], [0.5, 0.5]], dtype=np.float32)
    in_fov = np.array([True, False])
    path = write_labeled_cloud(
        tmp_path / "two.ply",
        xyz,
        labels,
        colors,
        scores=scores,
        in_fov=in_fov,
        extra={"range": np.array([7, -1], dtype=np.int16)},
        class_names=["ground", "thing"],
    )
    header = (
        b"ply\nformat binary_little_endian 1.0\ncomment semfuse labeled scan\n"
        b"element vertex 2\nproperty float x\nproperty float y\nproperty float z\n"
        b"property uchar red\nproperty uchar green\nproperty uchar blue\n"
        b"property uchar label\nproperty uchar in_fov\nproperty float score_ground\n"
        b"property float score_thing\nproperty short range\nend_header\n"
    )
    body = struct.pack("<fffBBBBBffh", 1.0, -2.0, 3.5, 10, 20, 30, 1, 1, 0.25, 0.75, 7)
    body += struct.pack("<fffBBBBBffh", 0.25, 0.0, -1.0, 0, 0, 0, 255, 0, 0.5, 0.5, -1)
    assert path.read_bytes() == header + body
    parsed = read_ply_header(path)
    assert parsed.format == "binary_little_endian"
    assert parsed.data_offset == len(header)
    assert [p.name for p in parsed.element("vertex").properties][-1] == "range"


def test_optional_parts_are_omitted_and_colours_default_to_the_taxonomy(tmp_path: Path) -> None:
    xyz = np.zeros((3, 3), dtype=np.float64)  # float64 positions are stored as float32
    labels = np.array([0, 11, 255], dtype=np.uint8)
    path = write_labeled_cloud(tmp_path / "s.ply", xyz, labels, None)
    props = read_ply(path)
    assert list(props) == ["x", "y", "z", "red", "green", "blue", "label"]
    cloud = read_labeled_cloud(path)
    assert cloud.scores is None and cloud.in_fov is None and cloud.class_names == ()
    assert cloud.colors is not None
    np.testing.assert_array_equal(cloud.colors, [[128, 64, 128], [0, 0, 142], [0, 0, 0]])


def test_empty_cloud_round_trips(tmp_path: Path) -> None:
    c = _cloud(0)
    path = write_labeled_cloud(tmp_path / "e.ply", c.xyz, c.labels, c.colors, scores=c.scores)
    cloud = read_labeled_cloud(path)
    assert cloud.num_points == 0
    assert cloud.scores is not None and cloud.scores.shape == (0, TAX.num_classes)


@settings(
    max_examples=25, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(
    n=st.integers(0, 50),
    num_classes=st.integers(1, 6),
    dtype=st.sampled_from(["u1", "i1", "u2", "i2", "u4", "i4", "f4", "f8"]),
    seed=st.integers(0, 2**16),
)
def test_round_trip_property(
    tmp_path: Path, n: int, num_classes: int, dtype: str, seed: int
) -> None:
    rng = np.random.default_rng(seed)
    xyz = rng.normal(size=(n, 3)).astype(np.float32)
    labels = rng.integers(0, 256, n, dtype=np.uint8)
    colors = rng.integers(0, 256, (n, 3), dtype=np.uint8)
    scores = rng.random((n, num_classes)).astype(np.float32)
    values = (rng.random(n) * 100).astype(dtype)
    names = [f"c{i}" for i in range(num_classes)]
    path = write_labeled_cloud(
        tmp_path / "p.ply",
        xyz,
        labels,
        colors,
        scores=scores,
        extra={"v": values},
        class_names=names,
    )
    cloud = read_labeled_cloud(path)
    np.testing.assert_array_equal(cloud.xyz, xyz)
    assert cloud.scores is not None
    np.testing.assert_array_equal(cloud.scores, scores)
    assert cloud.extra["v"].dtype == np.dtype(dtype)
    np.testing.assert_array_equal(cloud.extra["v"], values)


def test_open3d_reads_positions_and_colours(tmp_path: Path) -> None:
    o3d = pytest.importorskip("open3d")
    c = _cloud(500)
    path = write_labeled_cloud(
        tmp_path / "o.ply",
        c.xyz,
        c.labels,
        c.colors,
        scores=c.scores,
        in_fov=c.in_fov,
        extra={"label_lidar": c.labels},
    )
    pcd = o3d.io.read_point_cloud(str(path))
    np.testing.assert_array_equal(np.asarray(pcd.points), c.xyz.astype(np.float64))
    np.testing.assert_array_equal(np.rint(np.asarray(pcd.colors) * 255), c.colors)


def test_reads_big_endian_and_skips_earlier_elements(tmp_path: Path) -> None:
    vertices = np.zeros(
        4,
        dtype=[
            ("x", ">f4"),
            ("y", ">f4"),
            ("z", ">f4"),
            ("label", "u1"),
            ("t", ">f8"),
            ("ring", ">u2"),
        ],
    )
    vertices["x"] = [1.0, 2.0, 3.0, 4.0]
    vertices["y"] = [-1.5, 0.0, 1.5, 3.0]
    vertices["z"] = 0.5
    vertices["label"] = [0, 3, 255, 14]
    vertices["t"] = [0.0, 1e-9, 2.5, -7.0]
    vertices["ring"] = [0, 1, 127, 65535]
    meta = np.array([42, -1], dtype=">i4")
    header = (
        "ply\nformat binary_big_endian 1.0\nelement meta 2\nproperty int32 value\n"
        "element vertex 4\nproperty float32 x\nproperty float32 y\nproperty float32 z\n"
        "property uint8 label\nproperty float64 t\nproperty uint16 ring\nend_header\n"
    )
    path = tmp_path / "be.ply"
    path.write_bytes(header.encode() + meta.tobytes() + vertices.tobytes())
    props = read_ply(path)
    for name in ("x", "y", "z", "label", "t", "ring"):
        assert props[name].dtype.isnative
        np.testing.assert_array_equal(props[name], vertices[name])
    np.testing.assert_array_equal(read_ply(path, "meta")["value"], [42, -1])
    cloud = read_labeled_cloud(path)
    assert cloud.colors is None and cloud.labels is not None
    np.testing.assert_array_equal(cloud.labels, [0, 3, 255, 14])
    assert list(cloud.extra) == ["t", "ring"]


def _ply(tmp_path: Path, text: str, data: bytes = b"") -> Path:
    path = tmp_path / "bad.ply"
    path.write_bytes(text.encode() + data)
    return path


def test_reader_errors_are_export_errors(tmp_path: Path) -> None:
    # The reader is semfuse_cli.io.ply, whose tests cover every malformed file; export
    # raises its own PlyFormatError with the reader's message.
    with pytest.raises(PlyFormatError, match="is not a PLY file"):
        read_ply(_ply(tmp_path, "PK\x03\x04 zip"))
    with pytest.raises(PlyFormatError, match="ends before its 'end_header' line"):
        read_ply_header(_ply(tmp_path, "ply\nformat ascii 1.0\nelement vertex 1\n"))
    face_only = _ply(tmp_path, "ply\nformat ascii 1.0\nelement face 0\nend_header\n")
    with pytest.raises(PlyFormatError, match="has no element 'vertex'; its elements are face"):
        read_ply(face_only)
    with pytest.raises(PlyFormatError, match="has no element 'vertex'"):
        read_labeled_cloud(face_only)


def test_missing_file_and_missing_xyz(tmp_path: Path) -> None:
    with pytest.raises(PlyFormatError, match="cannot open PLY file"):
        read_ply(tmp_path / "absent.ply")
    path = _ply(
        tmp_path,
        "ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\nend_header\n",
        b"1 2\n",
    )
    with pytest.raises(PlyFormatError, match=r"has no z vertex property \(it has: x, y\)"):
        read_labeled_cloud(path)
    path = _ply(
        tmp_path,
        "ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\n"
        "property float y\nproperty float z\nproperty int label\nend_header\n",
        b"1 2 3 300\n",
    )
    with pytest.raises(PlyFormatError, match=r"'label' must hold integer class ids in 0\.\.255"):
        read_labeled_cloud(path)


def _write(tmp_path: Path, **overrides: Any) -> None:
    c = replace(_cloud(4), **overrides)
    write_labeled_cloud(
        tmp_path / "w.ply",
        c.xyz,
        c.labels,
        c.colors,
        scores=c.scores,
        in_fov=c.in_fov,
        extra=c.extra,
        class_names=c.class_names,
        comments=c.comments,
    )


@pytest.mark.parametrize(
    ("overrides", "match"),
    [
        ({"xyz": np.zeros((4, 2), np.float32)}, r"xyz must be an \(N, 3\) float array"),
        ({"xyz": np.zeros((4, 3), np.int32)}, "xyz must be"),
        ({"labels": np.zeros(4, np.int64)}, r"labels must be \(4,\) uint8"),
        ({"labels": np.zeros(5, np.uint8)}, r"labels must be \(4,\) uint8"),
        ({"colors": np.zeros((4, 3), np.float32)}, r"colors must be \(4, 3\) uint8"),
        ({"in_fov": np.zeros(4, np.uint8)}, r"in_fov must be \(4,\) bool"),
        ({"scores": np.zeros((3, 15), np.float32)}, r"scores must be \(4, C\)"),
        ({"scores": np.zeros((4, 3), np.float32)}, "scores have 3 columns but there are 15"),
        (
            {"scores": np.zeros((4, 2), np.float32), "class_names": ["a b", "c"]},
            "cannot be a PLY property name",
        ),
        ({"scores": np.zeros((4, 2), np.float32), "class_names": ["a", "a"]}, "class names repeat"),
        ({"extra": {"has space": np.zeros(4)}}, "is not valid in a PLY header"),
        ({"extra": {"label": np.zeros(4)}}, "clashes with a built-in property"),
        ({"extra": {"score_road": np.zeros(4)}}, "clashes with a built-in property"),
        ({"extra": {"r": np.zeros(3)}}, r"must have shape \(4,\)"),
        ({"extra": {"big": np.array([0, 1, 2, 2**40])}}, "do not fit PLY's 32-bit int"),
        ({"extra": {"cplx": np.zeros(4, np.complex64)}}, "which PLY cannot store"),
        ({"comments": ["two\nlines"]}, "must be one line"),
    ],
)
def test_bad_inputs_are_reported(tmp_path: Path, overrides: dict[str, object], match: str) -> None:
    with pytest.raises(ExportInputError, match=match):
        _write(tmp_path, **overrides)
    assert list(tmp_path.iterdir()) == []


def test_missing_folder(tmp_path: Path) -> None:
    c = _cloud(2)
    with pytest.raises(ExportFileError, match="does not exist"):
        write_labeled_cloud(tmp_path / "no" / "s.ply", c.xyz, c.labels, c.colors)


@pytest.mark.parametrize("ascii_format", [True, False])
def test_reads_what_open3d_writes(tmp_path: Path, ascii_format: bool) -> None:
    o3d = pytest.importorskip("open3d")
    c = _cloud(50)
    pcd = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(c.xyz.astype(np.float64)))
    pcd.colors = o3d.utility.Vector3dVector(c.colors / 255.0)
    path = tmp_path / "o3d.ply"
    assert o3d.io.write_point_cloud(str(path), pcd, write_ascii=ascii_format)
    assert read_ply_header(path).format == ("ascii" if ascii_format else "binary_little_endian")
    cloud = read_labeled_cloud(path)
    if ascii_format:  # Open3D prints 6 significant digits
        np.testing.assert_allclose(cloud.xyz, c.xyz, rtol=1e-5, atol=1e-5)
    else:  # float32 -> double -> float32 is exact
        np.testing.assert_array_equal(cloud.xyz, c.xyz)
    assert cloud.colors is not None
    np.testing.assert_array_equal(cloud.colors, c.colors)


REAL = Path(__file__).resolve().parents[2].parent / "shared" / "real"


@pytest.mark.real
def test_reads_the_real_annotated_map() -> None:
    path = REAL / "semantickitti_000000" / "annotated_map_25cm.ply"
    if not path.is_file():
        pytest.skip(f"real data not present: {path} (see ../shared/real/README.md)")
    props = read_ply(path)
    assert list(props)[:4] == ["x", "y", "z", "label"]
    assert props["label"].dtype == np.uint16
    assert props["x"].shape == (34_436,)
    ids, counts = np.unique(props["label"], return_counts=True)
    by_id = dict(zip(ids.tolist(), counts.tolist(), strict=True))
    # voxel counts from the README's table
    assert by_id[0] == 4057 and by_id[10] == 547 and by_id[40] == 3152 and by_id[70] == 10812
    # each vertex is a centroid inside its 0.25 m voxel: all finite, within KITTI's range
    xyz = np.stack([props[a] for a in "xyz"], axis=1)
    assert np.isfinite(xyz).all() and np.abs(xyz).max() < 100.0
    assert "voxel_size 0.25" in read_ply_header(path).comments
