"""Damaged and foreign .npz maps: each one MapFileError (for loading, exporting and
merging alike), never a traceback, a pickle that is run, or an allocation a header asks for."""

from __future__ import annotations

import struct
import zipfile
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from semfuse_cli.mapping import MapConfig, MapFileError, SemanticVoxelMap
from semfuse_cli.mapping.merge import merge_maps

C = 5


@pytest.fixture
def good(tmp_path: Path) -> Path:
    rng = np.random.default_rng(0)
    voxel_map = SemanticVoxelMap(C, MapConfig(horizon_scans=2))
    for k in range(4):
        xyz = rng.uniform(-1.0, 1.0, size=(200, 3)).astype(np.float32)
        voxel_map.integrate(xyz, rng.dirichlet(np.ones(C), 200).astype(np.float32), 1000 + k)
    path = tmp_path / "good.npz"
    voxel_map.save_npz(path)
    return path


def _arrays(path: Path) -> dict[str, Any]:
    with np.load(path) as data:
        return {k: data[k] for k in data.files}


def _saved(path: Path, content: dict[str, Any], *, pickle: bool = False) -> Path:
    with path.open("wb") as fh:
        np.savez(fh, allow_pickle=pickle, **content)
    return path


def test_a_truncated_map_is_an_error(good: Path, tmp_path: Path) -> None:
    raw = good.read_bytes()
    for fraction in (0.1, 0.5, 0.9, 0.999):
        cut = tmp_path / f"cut{fraction}.npz"
        cut.write_bytes(raw[: int(len(raw) * fraction)])
        with pytest.raises(MapFileError, match=r"cut.*\.npz"):
            SemanticVoxelMap.load_npz(cut)


def test_a_pickle_inside_the_map_is_refused_unread(good: Path, tmp_path: Path) -> None:
    content = _arrays(good)
    content["voxel_mean"] = np.array([{"run": "me"}], dtype=object)
    path = _saved(tmp_path / "pickle.npz", content, pickle=True)
    with pytest.raises(MapFileError, match="array 'voxel_mean' holds Python objects"):
        SemanticVoxelMap.load_npz(path)


@pytest.mark.parametrize(
    ("key", "value", "message"),
    [
        ("voxel_num_points", np.zeros(3, np.float64), r"'num_points' is float64 of shape \(3,\)"),
        ("voxel_mean", None, "lacks the per-voxel column 'mean'"),
        ("version", np.array("one"), "format version -1"),
        ("num_classes", np.array([5, 5]), "invalid map header"),
        ("scan_stamps_ns", np.array(7), r"'scan_stamps_ns' is int64 of shape \(\)"),
        ("window_offsets", np.array([0.0, 1.0]), "'window_offsets' is float64"),
        ("window_rows", None, "lacks the scan window"),
    ],
)
def test_wrong_keys_types_and_shapes_are_errors(
    good: Path, tmp_path: Path, key: str, value: Any, message: str
) -> None:
    content = _arrays(good)
    if value is None:
        del content[key]
    else:
        content[key] = value
    with pytest.raises(MapFileError, match=message):
        SemanticVoxelMap.load_npz(_saved(tmp_path / "bad.npz", content))


def test_values_a_map_cannot_hold_are_errors(good: Path, tmp_path: Path) -> None:
    content = _arrays(good)
    mean = content["voxel_mean"].copy()
    mean[0, 0] = np.nan
    with pytest.raises(MapFileError, match="'mean' holds NaN or infinite values"):
        SemanticVoxelMap.load_npz(_saved(tmp_path / "nan.npz", {**content, "voxel_mean": mean}))
    first = content["voxel_first_scan"].copy()
    first[0] = 4_000_000_000
    with pytest.raises(MapFileError, match="first_scan is scan 4000000000, but the map has 4"):
        SemanticVoxelMap.load_npz(
            _saved(tmp_path / "scan.npz", {**content, "voxel_first_scan": first})
        )


def test_a_header_declaring_more_than_the_file_holds_is_refused(good: Path, tmp_path: Path) -> None:
    """The .npy header of one array is patched to claim 2**40 rows: numpy would allocate
    them before reading."""
    bomb = tmp_path / "bomb.npz"
    with zipfile.ZipFile(good) as src, zipfile.ZipFile(bomb, "w") as dst:
        for info in src.infolist():
            data = src.read(info)
            if info.filename == "voxel_keys.npy":
                start = data.index(b"(") + 1
                end = data.index(b",", start)
                data = data[:start] + str(2**40).encode().ljust(end - start) + data[end:]
            dst.writestr(info, data)
    before = _rss_mb()
    with pytest.raises(MapFileError, match=r"array 'voxel_keys' declares 8796093022208 bytes"):
        SemanticVoxelMap.load_npz(bomb)
    assert _rss_mb() - before < 100


def _rss_mb() -> float:
    import resource

    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def test_a_foreign_npz_is_no_map(tmp_path: Path) -> None:
    path = _saved(tmp_path / "other.npz", {"points": np.zeros((4, 3))})
    with pytest.raises(MapFileError, match="no semfuse voxel map"):
        SemanticVoxelMap.load_npz(path)


def test_merging_starts_from_loaded_maps_so_a_damaged_one_fails_first(
    good: Path, tmp_path: Path
) -> None:
    maps = [SemanticVoxelMap.load_npz(good)]
    broken = tmp_path / "broken.npz"
    broken.write_bytes(good.read_bytes()[:-100])
    with pytest.raises(MapFileError, match=r"broken\.npz"):
        maps.append(SemanticVoxelMap.load_npz(broken))
    assert merge_maps(maps[0], maps[0]).num_voxels == maps[0].num_voxels


def test_the_zip_directory_must_be_intact(good: Path, tmp_path: Path) -> None:
    raw = bytearray(good.read_bytes())
    end = raw.rindex(b"PK\x05\x06")  # end of central directory
    struct.pack_into("<I", raw, end + 16, len(raw) * 2)  # its offset, beyond the file
    path = tmp_path / "dir.npz"
    path.write_bytes(bytes(raw))
    with pytest.raises(MapFileError, match=r"is no readable \.npz file"):
        SemanticVoxelMap.load_npz(path)
