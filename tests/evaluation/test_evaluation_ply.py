"""The PLY vertex reader: every storage format, skipped elements, and malformed files."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from evaluation_testdata import write_ply
from numpy.typing import NDArray

from semfuse_cli.evaluation import EvaluationError, PlyFormatError, read_ply_vertices

FIELDS: dict[str, NDArray[np.generic]] = {
    "x": np.array([0.5, -1.25, 3.0], dtype=np.float32),
    "y": np.array([1.0, 2.0, -3.5], dtype=np.float32),
    "z": np.array([0.0, 0.25, 9.75], dtype=np.float32),
    "label": np.array([0, 40, 65535], dtype=np.uint16),
    "in_fov": np.array([1, 0, 1], dtype=np.uint8),
    "range": np.array([1.5, 2.5, 100.0], dtype=np.float64),
    "instance": np.array([-7, 0, 2_000_000], dtype=np.int32),
}


@pytest.mark.parametrize("fmt", ["binary_little_endian", "binary_big_endian", "ascii"])
def test_round_trip_every_format(tmp_path: Path, fmt: str) -> None:
    path = write_ply(tmp_path / "c.ply", FIELDS, fmt=fmt, comments=["voxel_size 0.25", "hi"])
    ply = read_ply_vertices(path)
    assert ply.format == fmt
    assert ply.num_vertices == 3
    assert ply.property_names == tuple(FIELDS)
    assert ply.comments == ("voxel_size 0.25", "hi")
    for name, values in FIELDS.items():
        assert ply.vertices.dtype[name] == values.dtype.newbyteorder("=")
        np.testing.assert_array_equal(ply.vertices[name], values)


@pytest.mark.parametrize("fmt", ["binary_little_endian", "ascii"])
def test_elements_before_vertex_are_skipped(tmp_path: Path, fmt: str) -> None:
    path = write_ply(tmp_path / "c.ply", FIELDS, fmt=fmt, before=[("camera", 5)])
    np.testing.assert_array_equal(read_ply_vertices(path).vertices["label"], FIELDS["label"])


def test_empty_vertex_element(tmp_path: Path) -> None:
    empty = {k: v[:0] for k, v in FIELDS.items()}
    for fmt in ("binary_little_endian", "ascii"):
        ply = read_ply_vertices(write_ply(tmp_path / f"{fmt}.ply", empty, fmt=fmt))
        assert ply.num_vertices == 0
        assert ply.property_names == tuple(FIELDS)


def test_crlf_header(tmp_path: Path) -> None:
    path = tmp_path / "crlf.ply"
    header = "ply\r\nformat ascii 1.0\r\nelement vertex 1\r\nproperty float x\r\nend_header\r\n"
    path.write_bytes(header.encode() + b"2.5\r\n")
    assert read_ply_vertices(path).vertices["x"].tolist() == [2.5]


def _header(*lines: str) -> bytes:
    return ("\n".join(["ply", *lines, "end_header"]) + "\n").encode()


@pytest.mark.parametrize(
    ("content", "match"),
    [
        (b"solid cube\n", "is not a PLY file: it starts with 'solid cube'"),
        (b"ply\nformat ascii 1.0\nelement vertex 1\n", "no 'end_header' line"),
        (_header("format binary_middle_endian 1.0"), "unknown PLY format 'binary_middle_endian'"),
        (_header("element vertex 1", "property float x"), "no 'format' line"),
        (_header("format ascii 1.0", "property float x"), "'property' before any 'element'"),
        (
            _header("format ascii 1.0", "element vertex 1", "property float128 x"),
            "expected 'property <type> <name>'",
        ),
        (_header("format ascii 1.0", "element vertex many"), "expected 'element <name> <count>'"),
        (_header("format ascii 1.0", "element face 0"), "has no 'vertex' element"),
        (
            _header("format ascii 1.0", "element vertex 1", "property list uchar int idx"),
            "vertex properties idx are lists",
        ),
        (
            _header(
                "format binary_little_endian 1.0",
                "element face 1",
                "property list uchar int idx",
                "element vertex 1",
                "property float x",
            ),
            "before the vertex element has list properties",
        ),
        (
            _header("format ascii 1.0", "element vertex 1", "property float x", "property float x"),
            "vertex property names repeat",
        ),
        (_header("format ascii 1.0", "bogus line"), "unknown keyword 'bogus'"),
        (
            _header("format binary_little_endian 1.0", "element vertex 4", "property float x")
            + b"\x00" * 10,
            r"truncated: the header declares 4 vertices \(16 bytes\), but only 10",
        ),
        (
            _header("format ascii 1.0", "element vertex 3", "property float x") + b"1\n2\n",
            "declares 3 vertices, the file has 2 vertex lines",
        ),
        (
            _header("format ascii 1.0", "element vertex 2", "property float x") + b"1 2\n3 4\n",
            "must hold 1 values each",
        ),
        (
            _header("format ascii 1.0", "element vertex 1", "property float x") + b"abc\n",
            "malformed ASCII vertex data",
        ),
        (b"ply\n\xff\xfe binary junk\n", "is not ASCII text"),
    ],
)
def test_malformed_files(tmp_path: Path, content: bytes, match: str) -> None:
    path = tmp_path / "bad.ply"
    path.write_bytes(content)
    with pytest.raises(PlyFormatError, match=match):
        read_ply_vertices(path)


def test_missing_file(tmp_path: Path) -> None:
    with pytest.raises(EvaluationError, match=r"nope\.ply does not exist"):
        read_ply_vertices(tmp_path / "nope.ply")
