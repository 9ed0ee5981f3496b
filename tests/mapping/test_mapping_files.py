"""Lossless .npz round trips and the PLY export, both written atomically."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest
from numpy.typing import NDArray

from semfuse_cli.mapping import (
    MapConfig,
    MapFileError,
    MapInputError,
    SemanticVoxelMap,
    default_palette,
    write_map_ply,
)
from semfuse_cli.mapping.config import Horizon
from semfuse_cli.mapping.ply import ply_vertex_dtype

F32 = NDArray[np.float32]
C = 5


def build_map(config: MapConfig, scans: int = 6, seed: int = 0) -> SemanticVoxelMap:
    rng = np.random.default_rng(seed)
    voxel_map = SemanticVoxelMap(C, config)
    for k in range(scans):
        xyz = rng.uniform(-1.0, 1.0, size=(300, 3)).astype(np.float32)
        probs = rng.dirichlet(np.full(C, 0.5), size=300).astype(np.float32)
        voxel_map.integrate(xyz, probs, 10_000 + k)
    return voxel_map


def assert_identical(a: SemanticVoxelMap, b: SemanticVoxelMap) -> None:
    for horizon in ("short", "long"):
        sa, sb = a.snapshot(horizon), b.snapshot(horizon)
        for name in ("keys", "means", "log_probs", "counts", "scan_counts", "first_ns", "last_ns"):
            np.testing.assert_array_equal(getattr(sa, name), getattr(sb, name), err_msg=name)


@pytest.mark.parametrize(
    "config",
    [
        MapConfig(horizon_scans=3),
        MapConfig(
            horizon_scans=3,
            deque_dtype="float32",
            dynamic_policy="short_only",
            dynamic_classes=(4,),
        ),
        MapConfig(horizon_scans=4, eviction="drop", voxel_size=0.4),
        MapConfig(horizon_scans=0, point_fusion="mean"),
    ],
)
def test_npz_round_trip_is_lossless_and_continues_identically(
    tmp_path: Path, config: MapConfig
) -> None:
    original = build_map(config)
    path = tmp_path / "map.npz"
    original.save_npz(path)
    loaded = SemanticVoxelMap.load_npz(path)
    assert loaded.config == original.config and loaded.num_classes == C
    np.testing.assert_array_equal(loaded.scan_stamps_ns, original.scan_stamps_ns)
    state_a, _, window_a = original._state()
    state_b, _, window_b = loaded._state()
    assert state_a.keys() == state_b.keys()
    for name in state_a:
        np.testing.assert_array_equal(state_a[name], state_b[name], err_msg=name)
    assert [r.scan_id for r in window_a] == [r.scan_id for r in window_b]
    for ra, rb in zip(window_a, window_b, strict=True):
        for name in ("rows", "obs", "dynamic"):
            np.testing.assert_array_equal(getattr(ra, name), getattr(rb, name), err_msg=name)
            assert getattr(ra, name).dtype == getattr(rb, name).dtype

    rng = np.random.default_rng(99)
    for k in range(4):  # the ring buffers continue exactly where they stopped
        xyz = rng.uniform(-1.0, 1.0, size=(200, 3)).astype(np.float32)
        probs = rng.dirichlet(np.ones(C), size=200).astype(np.float32)
        for voxel_map in (original, loaded):
            voxel_map.integrate(xyz, probs, 20_000 + k)
    if config.keeps_short and config.keeps_long:
        assert_identical(original, loaded)
    else:
        horizon: Horizon = "short" if config.keeps_short else "long"
        np.testing.assert_array_equal(
            original.snapshot(horizon).log_probs, loaded.snapshot(horizon).log_probs
        )
    assert [p.name for p in tmp_path.iterdir()] == ["map.npz"]  # no temporary left


def test_npz_of_an_empty_map(tmp_path: Path) -> None:
    SemanticVoxelMap(C).save_npz(tmp_path / "empty.npz")
    loaded = SemanticVoxelMap.load_npz(tmp_path / "empty.npz")
    assert loaded.num_voxels == 0 and loaded.num_scans == 0


def _resave(source: Path, target: Path, **changes: NDArray[np.generic] | None) -> None:
    with np.load(source) as data:
        content = {k: data[k] for k in data.files}
    for key, value in changes.items():
        if value is None:
            del content[key]
        else:
            content[key] = value
    np.savez(target, **content)


def test_npz_errors(tmp_path: Path) -> None:
    good = tmp_path / "good.npz"
    build_map(MapConfig(horizon_scans=2)).save_npz(good)
    with pytest.raises(MapFileError, match="no map file at"):
        SemanticVoxelMap.load_npz(tmp_path / "missing.npz")
    (tmp_path / "junk.npz").write_bytes(b"not a zip file")
    with pytest.raises(MapFileError, match=r"is no readable \.npz file"):
        SemanticVoxelMap.load_npz(tmp_path / "junk.npz")
    np.savez(tmp_path / "other.npz", a=np.zeros(3))
    with pytest.raises(MapFileError, match="no semfuse voxel map"):
        SemanticVoxelMap.load_npz(tmp_path / "other.npz")
    _resave(good, tmp_path / "v9.npz", version=np.array(9))
    with pytest.raises(MapFileError, match="format version 9; this semfuse reads version 1"):
        SemanticVoxelMap.load_npz(tmp_path / "v9.npz")
    _resave(good, tmp_path / "nocol.npz", voxel_mean=None)
    with pytest.raises(MapFileError, match="lacks the per-voxel column 'mean'"):
        SemanticVoxelMap.load_npz(tmp_path / "nocol.npz")
    _resave(good, tmp_path / "badcfg.npz", config=np.array('{"voxel_size": -1}'))
    with pytest.raises(MapFileError, match="invalid map header"):
        SemanticVoxelMap.load_npz(tmp_path / "badcfg.npz")
    with np.load(good) as data:
        keys = data["voxel_keys"].copy()
        mean = data["voxel_mean"]
    keys[1] = keys[0]
    _resave(good, tmp_path / "dup.npz", voxel_keys=keys)
    with pytest.raises(MapFileError, match="duplicate or malformed voxel keys"):
        SemanticVoxelMap.load_npz(tmp_path / "dup.npz")
    _resave(good, tmp_path / "short.npz", voxel_mean=mean[:-1])
    with pytest.raises(MapFileError, match="inconsistent map state"):
        SemanticVoxelMap.load_npz(tmp_path / "short.npz")
    _resave(good, tmp_path / "scans.npz", scan_stamps_ns=np.zeros(1, np.int64))
    with pytest.raises(MapFileError, match=r"first_scan is scan \d+, but the map has 1 scans"):
        SemanticVoxelMap.load_npz(tmp_path / "scans.npz")
    _resave(good, tmp_path / "nowin.npz", window_rows=None)
    with pytest.raises(MapFileError, match="lacks the scan window"):
        SemanticVoxelMap.load_npz(tmp_path / "nowin.npz")


def read_ply(
    path: Path, num_classes: int, names: list[str] | None = None
) -> tuple[list[str], NDArray[np.void]]:
    raw = path.read_bytes()
    end = raw.index(b"end_header\n") + len(b"end_header\n")
    header = raw[:end].decode("ascii").splitlines()
    return header, np.frombuffer(raw[end:], dtype=ply_vertex_dtype(num_classes, names))


@pytest.mark.parametrize("position", ["center", "mean"])
def test_ply_holds_every_voxel_property(tmp_path: Path, position: str) -> None:
    snap = build_map(MapConfig(horizon_scans=2)).snapshot("long")
    colors = np.array([[i * 10, 255 - i, 7] for i in range(C)], dtype=np.uint8)
    path = tmp_path / "map.ply"
    names = [f"class{i}" for i in range(C)]
    write_map_ply(
        snap, path, colors=colors, position=position, class_names=names,  # type: ignore[arg-type]
    )  # fmt: skip
    header, vertices = read_ply(path, C, names)
    assert header[:2] == ["ply", "format binary_little_endian 1.0"]
    assert f"element vertex {snap.num_voxels}" in header
    props = [line for line in header if line.startswith("property")]
    assert props[:9] == [
        "property float x",
        "property float y",
        "property float z",
        "property uchar label",
        "property uchar red",
        "property uchar green",
        "property uchar blue",
        "property int count",
        "property float entropy",
    ]
    assert props[9:] == [f"property float score_class{i}" for i in range(C)]
    xyz = np.stack([vertices["x"], vertices["y"], vertices["z"]], axis=1)
    np.testing.assert_array_equal(xyz, snap.centers if position == "center" else snap.means)
    np.testing.assert_array_equal(vertices["label"], snap.labels)
    np.testing.assert_array_equal(vertices["red"], colors[snap.labels, 0])
    np.testing.assert_array_equal(vertices["green"], colors[snap.labels, 1])
    np.testing.assert_array_equal(vertices["count"], snap.counts)
    # The clouds' unit: nats / ln C, 0 certain .. 1 uniform.
    np.testing.assert_allclose(vertices["entropy"], snap.entropy / np.log(C), rtol=1e-6)
    assert vertices["entropy"].min() >= 0.0 and vertices["entropy"].max() <= 1.0 + 1e-6
    assert "comment entropy normalized 0..1 (nats / ln C)" in header
    probs = np.stack([vertices[f"score_class{i}"] for i in range(C)], axis=1)
    np.testing.assert_array_equal(probs, snap.probs)
    assert [p.name for p in tmp_path.iterdir()] == ["map.ply"]


def test_ply_reads_back_with_open3d(tmp_path: Path) -> None:
    o3d = pytest.importorskip("open3d")
    snap = build_map(MapConfig()).snapshot("short")
    write_map_ply(snap, tmp_path / "map.ply")
    cloud = o3d.t.io.read_point_cloud(str(tmp_path / "map.ply"))
    np.testing.assert_array_equal(cloud.point.positions.numpy(), snap.centers)
    np.testing.assert_array_equal(cloud.point.label.numpy()[:, 0], snap.labels)
    np.testing.assert_array_equal(cloud.point.colors.numpy(), default_palette(C)[snap.labels])
    np.testing.assert_array_equal(cloud.point["count"].numpy()[:, 0], snap.counts)


def test_default_palette_is_distinct() -> None:
    palette = default_palette(15)
    assert palette.shape == (15, 3) and palette.dtype == np.uint8
    assert np.unique(palette, axis=0).shape[0] == 15


def test_ply_argument_errors(tmp_path: Path) -> None:
    snap = build_map(MapConfig(), scans=1).snapshot("long")
    with pytest.raises(MapInputError, match=r"colors must be a \(5, 3\) uint8 table"):
        write_map_ply(snap, tmp_path / "a.ply", colors=np.zeros((4, 3), np.uint8))
    with pytest.raises(MapInputError, match="position must be 'center' or 'mean'"):
        write_map_ply(snap, tmp_path / "a.ply", position="corner")  # type: ignore[arg-type]
    with pytest.raises(MapFileError, match="does not exist; create it first"):
        write_map_ply(snap, tmp_path / "nowhere" / "a.ply")


def test_a_failed_write_keeps_the_old_file(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    path = tmp_path / "map.npz"
    path.write_bytes(b"previous content")

    def broken_replace(src: str | os.PathLike[str], dst: str | os.PathLike[str]) -> None:
        raise OSError(28, "No space left on device")

    monkeypatch.setattr("semfuse_cli.io.atomic.os.replace", broken_replace)
    with pytest.raises(MapFileError, match="No space left on device"):
        build_map(MapConfig(), scans=1).save_npz(path)
    assert path.read_bytes() == b"previous content"
    assert [p.name for p in tmp_path.iterdir()] == ["map.npz"]


def test_chunked_read_out_and_export_match_one_piece(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    voxel_map = build_map(MapConfig(horizon_scans=2))
    whole = voxel_map.snapshot("long")
    write_map_ply(whole, tmp_path / "whole.ply")
    monkeypatch.setattr("semfuse_cli.mapping._readout.CHUNK_ROWS", 7)
    monkeypatch.setattr("semfuse_cli.mapping.ply.PLY_CHUNK", 5)
    pieces = voxel_map.snapshot("long")
    for name in ("keys", "log_probs", "labels", "entropy", "counts"):
        np.testing.assert_array_equal(getattr(pieces, name), getattr(whole, name), err_msg=name)
    write_map_ply(pieces, tmp_path / "pieces.ply")
    assert (tmp_path / "pieces.ply").read_bytes() == (tmp_path / "whole.ply").read_bytes()
