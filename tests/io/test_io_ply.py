"""The PLY reader (every encoding, skipped elements, malformed files) and the writing core
(hand-computed bytes, chunks, byte order, errors)."""

from __future__ import annotations

import struct
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np
import pytest
from numpy.typing import NDArray

from semfuse_cli.io import (
    WRITE_TYPES,
    FileInputError,
    FileWriteError,
    PlyElement,
    PlyFormatError,
    PlyProperty,
    ply_properties,
    read_ply,
    read_ply_header,
    write_ply,
)

FIELDS: dict[str, NDArray[np.generic]] = {
    "x": np.array([0.5, -1.25, 3.0], dtype=np.float32),
    "y": np.array([1.0, 2.0, -3.5], dtype=np.float32),
    "z": np.array([0.0, 0.25, 9.75], dtype=np.float32),
    "label": np.array([0, 40, 65535], dtype=np.uint16),
    "in_fov": np.array([1, 0, 1], dtype=np.uint8),
    "range": np.array([1.5, 2.5, 100.0], dtype=np.float64),
    "instance": np.array([-7, 0, 2_000_000], dtype=np.int32),
    "small": np.array([-128, 0, 127], dtype=np.int8),
    "ring": np.array([0, 1, 65535], dtype=np.uint16),
    "offset": np.array([-30000, 0, 30000], dtype=np.int16),
    "id": np.array([0, 1, 2**32 - 1], dtype=np.uint32),
}


def _write_fields(
    path: Path,
    fields: Mapping[str, NDArray[np.generic]],
    *,
    fmt: str = "binary_little_endian",
    comments: Sequence[str] = (),
    before: Sequence[tuple[str, int]] = (),
) -> Path:
    """A vertex element with one property per field, in any encoding, written here (not
    with the writer under test). ``before``: elements (name, count) with one ``uchar v``
    property written before the vertex element, to check that the reader skips them."""
    names = list(fields)
    n = len(next(iter(fields.values())))
    order = ">" if fmt == "binary_big_endian" else "<"
    dtype = np.dtype([(k, order + fields[k].dtype.str[1:]) for k in names])
    rec = np.empty(n, dtype=dtype)
    for k in names:
        rec[k] = fields[k]
    lines = ["ply", f"format {fmt} 1.0", *(f"comment {c}" for c in comments)]
    for name, count in before:
        lines += [f"element {name} {count}", "property uchar v"]
    lines.append(f"element vertex {n}")
    lines += [f"property {WRITE_TYPES[dtype[k].str[1:]]} {k}" for k in names]
    head = ("\n".join([*lines, "end_header"]) + "\n").encode("ascii")
    if fmt == "ascii":
        skipped = "".join("7\n" * count for _, count in before)
        columns = [rec[k].tolist() for k in names]
        body = "".join(" ".join(repr(v) for v in row) + "\n" for row in zip(*columns, strict=True))
        path.write_bytes(head + (skipped + body).encode("ascii"))
    else:
        path.write_bytes(head + b"".join(bytes([7]) * c for _, c in before) + rec.tobytes())
    return path


# --------------------------------------------------------------------------------- reading


@pytest.mark.parametrize("fmt", ["binary_little_endian", "binary_big_endian", "ascii"])
def test_round_trip_every_format(tmp_path: Path, fmt: str) -> None:
    path = _write_fields(tmp_path / "c.ply", FIELDS, fmt=fmt, comments=["voxel_size 0.25", "hi"])
    header = read_ply_header(path)
    assert header.format == fmt
    assert header.comments == ("voxel_size 0.25", "hi")
    assert header.element("vertex").count == 3
    props = read_ply(path)
    assert list(props) == list(FIELDS)
    for name, values in FIELDS.items():
        assert props[name].dtype == values.dtype.newbyteorder("=")
        assert props[name].dtype.isnative
        np.testing.assert_array_equal(props[name], values)


@pytest.mark.parametrize("fmt", ["binary_little_endian", "binary_big_endian", "ascii"])
def test_elements_before_the_vertex_element_are_skipped(tmp_path: Path, fmt: str) -> None:
    path = _write_fields(tmp_path / "c.ply", FIELDS, fmt=fmt, before=[("camera", 5), ("x", 2)])
    np.testing.assert_array_equal(read_ply(path)["label"], FIELDS["label"])
    np.testing.assert_array_equal(read_ply(path, "camera")["v"], np.full(5, 7, np.uint8))


def test_empty_vertex_element(tmp_path: Path) -> None:
    empty = {k: v[:0] for k, v in FIELDS.items()}
    for fmt in ("binary_little_endian", "ascii"):
        props = read_ply(_write_fields(tmp_path / f"{fmt}.ply", empty, fmt=fmt))
        assert list(props) == list(FIELDS)
        assert all(v.shape == (0,) for v in props.values())


def test_crlf_header(tmp_path: Path) -> None:
    path = tmp_path / "crlf.ply"
    header = "ply\r\nformat ascii 1.0\r\nelement vertex 1\r\nproperty float x\r\nend_header\r\n"
    path.write_bytes(header.encode() + b"2.5\r\n")
    assert read_ply(path)["x"].tolist() == [2.5]
    assert read_ply_header(path).data_offset == len(header)


def test_reads_ascii_with_other_elements(tmp_path: Path) -> None:
    path = tmp_path / "a.ply"
    path.write_text(
        "ply\r\nformat ascii 1.0\r\ncomment made by hand\r\nobj_info anything\r\n"
        "element camera 1\r\nproperty float fx\r\n"
        "element vertex 3\r\nproperty float x\r\nproperty float y\r\nproperty float z\r\n"
        "property uchar label\r\nproperty int id\r\n"
        "element face 1\r\nproperty list uchar int vertex_indices\r\nend_header\r\n"
        "525.5\r\n"
        "1.5 -2 0.125 9 -7\r\n\r\n0 0 0 255 2147483647\r\n  3e2 1e-3 -4  0 0 \r\n"
        "3 0 1 2\r\n"
    )
    props = read_ply(path)
    np.testing.assert_array_equal(props["x"], np.array([1.5, 0.0, 300.0], dtype=np.float32))
    np.testing.assert_array_equal(props["y"], np.array([-2.0, 0.0, 1e-3], dtype=np.float32))
    np.testing.assert_array_equal(props["label"], np.array([9, 255, 0], dtype=np.uint8))
    assert props["id"].dtype == np.int32
    np.testing.assert_array_equal(props["id"], [-7, 2147483647, 0])
    assert read_ply(path, "camera") == {"fx": pytest.approx(np.array([525.5], np.float32))}
    header = read_ply_header(path)
    assert header.comments == ("made by hand",)  # obj_info is no comment
    face = header.element("face").properties[0]
    assert face.count_dtype == np.uint8 and face.dtype == np.int32
    with pytest.raises(PlyFormatError, match=r"list properties \(vertex_indices\)"):
        read_ply(path, "face")


def _header(*lines: str) -> bytes:
    return ("\n".join(["ply", *lines, "end_header"]) + "\n").encode()


_VERTEX_X = "format binary_little_endian 1.0", "element vertex 3", "property float x"


@pytest.mark.parametrize(
    ("content", "match"),
    [
        (b"solid cube\n", "is not a PLY file: it starts with 'solid cube', expected 'ply'"),
        (b"PK\x03\x04 zip", "is not a PLY file"),
        (b"ply\nformat ascii 1.0\nelement vertex 1\n", "ends before its 'end_header' line"),
        (b"ply\ncomment " + b"x" * (1 << 20) + b"\n", "no 'end_header' within the first"),
        (b"ply\n\xff\xfe binary junk\n", r"header \(line 2\) is not ASCII text"),
        (_header("format binary_middle_endian 1.0"), "unknown PLY format 'binary_middle_endian'"),
        (_header("element vertex 1", "property float x"), "no 'format' line"),
        (_header("format ascii 1.0", "property float x"), "'property' before any 'element'"),
        (
            _header("format ascii 1.0", "element vertex 1", "property half x"),
            "unknown PLY type 'half' in 'property half x'; expected 'property <type> <name>'",
        ),
        (
            _header("format ascii 1.0", "element vertex 1", "property float"),
            "malformed property line 'property float'",
        ),
        (
            _header("format ascii 1.0", "element vertex many"),
            "malformed element line 'element vertex many'; expected 'element <name> <count>'",
        ),
        (_header("format ascii 1.0", "element face 0"), "has no element 'vertex'; its elements"),
        (
            _header("format ascii 1.0", "element vertex 1", "property list uchar int idx"),
            r"element 'vertex' has list properties \(idx\)",
        ),
        (
            _header(
                "format binary_little_endian 1.0",
                "element face 1",
                "property list uchar int idx",
                "element vertex 1",
                "property float x",
            ),
            "element 'face' before the vertex element has list properties, .* cannot be skipped",
        ),
        (
            _header("format ascii 1.0", "element vertex 1", "property float x", "property float x"),
            "vertex property names repeat: x, x",
        ),
        (
            _header("format ascii 1.0", "bogus line"),
            r"unknown PLY header line 'bogus line' \(unknown keyword 'bogus'\)",
        ),
        (
            _header("format binary_little_endian 1.0", "element vertex 4", "property float x")
            + b"\x00" * 10,
            r"truncated: the header declares 4 vertex records \(16 bytes\), but only 10 bytes",
        ),
        (_header(*_VERTEX_X) + struct.pack("<ff", 1, 2), "3 vertex records .* holds 2 whole"),
        (
            _header("format ascii 1.0", "element vertex 3", "property float x") + b"1\n2\n",
            "declares 3 vertex records, but the file has 2 vertex lines",
        ),
        (
            _header("format ascii 1.0", "element vertex 2", "property float x") + b"1 2\n3 4\n",
            r"rows have 2 values, the header declares 1 properties \(x\); rows must hold 1",
        ),
        (
            _header("format ascii 1.0", "element vertex 1", "property float x") + b"abc\n",
            "malformed ascii vertex data",
        ),
    ],
)
def test_malformed_files(tmp_path: Path, content: bytes, match: str) -> None:
    path = tmp_path / "bad.ply"
    path.write_bytes(content)
    with pytest.raises(PlyFormatError, match=match):
        read_ply(path)


def test_missing_file(tmp_path: Path) -> None:
    with pytest.raises(PlyFormatError, match=r"cannot open PLY file .*nope\.ply: No such file"):
        read_ply(tmp_path / "nope.ply")
    with pytest.raises(PlyFormatError, match="cannot open PLY file"):
        read_ply_header(tmp_path / "nope.ply")


# --------------------------------------------------------------------------------- writing

_RECORD = np.dtype([("x", "<f4"), ("label", "u1"), ("count", "<i4"), ("t", "<f8")])


def _records(n: int, offset: int = 0) -> NDArray[np.void]:
    rec = np.zeros(n, dtype=_RECORD)
    rec["x"] = np.arange(offset, offset + n) * 0.5
    rec["label"] = np.arange(offset, offset + n) % 256
    rec["count"] = -np.arange(offset, offset + n)
    rec["t"] = np.arange(offset, offset + n) * 1e-9
    return rec


def test_header_and_bytes_are_as_computed_by_hand(tmp_path: Path) -> None:
    element = PlyElement("vertex", 2, ply_properties(_RECORD))
    path = write_ply(tmp_path / "h.ply", element, [_records(2)], comments=["voxel_size 0.25"])
    assert path == tmp_path / "h.ply"
    header = (
        b"ply\nformat binary_little_endian 1.0\ncomment voxel_size 0.25\nelement vertex 2\n"
        b"property float x\nproperty uchar label\nproperty int count\nproperty double t\n"
        b"end_header\n"
    )
    body = struct.pack("<fBid", 0.0, 0, 0, 0.0) + struct.pack("<fBid", 0.5, 1, -1, 1e-9)
    assert path.read_bytes() == header + body
    assert [p.name for p in tmp_path.iterdir()] == ["h.ply"]


def test_chunks_sub_arrays_and_big_endian_give_the_same_file(tmp_path: Path) -> None:
    element = PlyElement("vertex", 10, ply_properties(_RECORD))
    one = write_ply(tmp_path / "one.ply", element, [_records(10)]).read_bytes()
    sizes, starts = (1, 2, 3, 4), (0, 1, 3, 6)
    blocks = (_records(n, start) for n, start in zip(sizes, starts, strict=True))
    chunks = write_ply(tmp_path / "c.ply", element, blocks)
    assert chunks.read_bytes() == one
    big = _records(10).astype(_RECORD.newbyteorder(">"))
    assert write_ply(tmp_path / "be.ply", element, [big]).read_bytes() == one
    # a (3,) float32 sub-array lays out like three float properties
    xyz = np.arange(6, dtype=np.float32).reshape(2, 3)
    packed = np.zeros(2, dtype=[("xyz", "<f4", (3,))])
    packed["xyz"] = xyz
    names = tuple(PlyProperty(a, np.dtype("f4")) for a in "xyz")
    props = read_ply(write_ply(tmp_path / "s.ply", PlyElement("vertex", 2, names), [packed]))
    np.testing.assert_array_equal(np.stack([props[a] for a in "xyz"], axis=1), xyz)


@pytest.mark.parametrize(
    ("element", "records", "comments", "match"),
    [
        (PlyElement("vertex", 2, ply_properties(_RECORD)), [_records(2)], ["a\nb"], "one line"),
        (
            PlyElement("vertex", 1, (PlyProperty("has space", np.dtype("f4")),)),
            [np.zeros(1, "<f4")],
            [],
            "'has space' cannot be a PLY property name",
        ),
        (
            PlyElement("vertex", 1, (PlyProperty("c", np.dtype("c8")),)),
            [np.zeros(1, "c8")],
            [],
            "of dtype complex64 cannot be written",
        ),
        (
            PlyElement("face", 1, (PlyProperty("idx", np.dtype("i4"), np.dtype("u1")),)),
            [],
            [],
            "'idx' of dtype int32 cannot be written; the writer stores scalar",
        ),
        (
            PlyElement("vertex", 2, ply_properties(_RECORD)),
            [np.zeros(2, dtype=[("x", "<f4")])],
            [],
            "records of 4 bytes do not match the 17 bytes of the vertex properties",
        ),
        (
            PlyElement("vertex", 3, ply_properties(_RECORD)),
            [_records(2)],
            [],
            "announces 3 vertex records, but 2 were given",
        ),
    ],
)
def test_writer_errors_leave_no_file(
    tmp_path: Path,
    element: PlyElement,
    records: list[NDArray[np.void]],
    comments: list[str],
    match: str,
) -> None:
    with pytest.raises(FileInputError, match=match):
        write_ply(tmp_path / "w.ply", element, records, comments=comments)
    assert list(tmp_path.iterdir()) == []


def test_ply_properties_and_missing_folder(tmp_path: Path) -> None:
    props = ply_properties(np.dtype([("x", ">f4"), ("label", "u1")]))
    assert props == (PlyProperty("x", np.dtype("f4")), PlyProperty("label", np.dtype("u1")))
    with pytest.raises(FileInputError, match="is a sub-array"):
        ply_properties(np.dtype([("xyz", "<f4", (3,))]))
    with pytest.raises(FileInputError, match="need a structured dtype"):
        ply_properties(np.dtype("f4"))  # type: ignore[arg-type]
    element = PlyElement("vertex", 1, ply_properties(_RECORD))
    with pytest.raises(FileWriteError, match="does not exist; create it first"):
        write_ply(tmp_path / "nowhere" / "a.ply", element, [_records(1)])
