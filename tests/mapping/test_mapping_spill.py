"""Bounded memory: a map that spills tiles to disk equals the map that never did.

Tiny tiles (1 m) and a tiny working radius force many spills and reloads; the vehicle flies
out and back, so it returns to tiles it left. Everything is compared bit for bit: snapshots,
queries, PLY and npz bytes, and the maps' continuation.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest
from numpy.typing import NDArray

from semfuse_cli.mapping import MapConfig, MapFileError, SemanticVoxelMap, write_map_ply
from semfuse_cli.mapping.config import Horizon
from semfuse_cli.mapping.stored import MemoryTiles, TiledMap
from semfuse_cli.mapping.stream import write_map_npz_streamed, write_map_ply_streamed

F32 = NDArray[np.float32]
Scan = tuple[F32, F32, int]
C = 5
SNAPSHOT_FIELDS = (
    "keys",
    "centers",
    "means",
    "log_probs",
    "labels",
    "counts",
    "scan_counts",
    "first_ns",
    "last_ns",
    "entropy",
)


def tiled(**settings: Any) -> MapConfig:
    """A config with 3 m tiles of 0.5 m voxels kept within 3 m: spills all the time."""
    return MapConfig(voxel_size=0.5, tile_size=3.0, working_radius=3.0, **settings)


CONFIGS = [
    tiled(horizon_scans=3),
    tiled(
        horizon_scans=3, deque_dtype="float32", dynamic_policy="short_only", dynamic_classes=(4,)
    ),
    tiled(horizon_scans=4, eviction="drop"),
    tiled(horizon_scans=0, point_fusion="mean"),
]


def out_and_back(count: int, seed: int = 0, shift: float = 0.0) -> list[Scan]:
    """A sensor flying 1 m per scan along x and back, seeing +-2.5 m around itself."""
    rng = np.random.default_rng(seed)
    scans = []
    for k in range(count):
        x = float(k if k < count // 2 else count - k) + shift
        centre = np.array([x, 0.3 * np.sin(k), 0.0])
        xyz = (centre + rng.uniform(-2.5, 2.5, size=(300, 3))).astype(np.float32)
        probs = rng.dirichlet(np.full(C, 0.4), size=300).astype(np.float32)
        scans.append((xyz, probs, 1_000 + 10 * k + seed))
    return scans


def build(config: MapConfig, scans: list[Scan], spill_dir: Path | None) -> SemanticVoxelMap:
    voxel_map = SemanticVoxelMap(C, config, spill_dir=spill_dir)
    for xyz, probs, stamp in scans:
        voxel_map.integrate(xyz, probs, stamp)
    return voxel_map


def horizons(config: MapConfig) -> list[Horizon]:
    out: list[Horizon] = ["short"] if config.keeps_short else []
    return [*out, "long"] if config.keeps_long else out


def assert_same_snapshots(a: SemanticVoxelMap, b: SemanticVoxelMap) -> None:
    for horizon in horizons(a.config):
        sa, sb = a.snapshot(horizon), b.snapshot(horizon)
        for name in SNAPSHOT_FIELDS:
            np.testing.assert_array_equal(getattr(sa, name), getattr(sb, name), err_msg=name)


@pytest.mark.parametrize("config", CONFIGS)
def test_spilled_map_equals_the_map_that_stayed_in_memory(
    tmp_path: Path, config: MapConfig, monkeypatch: pytest.MonkeyPatch
) -> None:
    # Small chunks and blocks, so that the streams cut the map into many pieces.
    monkeypatch.setattr("semfuse_cli.mapping._readout.CHUNK_ROWS", 64)
    monkeypatch.setattr("semfuse_cli.mapping.ply.PLY_CHUNK", 128)
    monkeypatch.setattr("semfuse_cli.mapping.stream.BLOCK_ROWS", 50)
    scans = out_and_back(30)
    memory = build(config, scans, None)
    spilled = build(config, scans, tmp_path / "tiles")
    stats = spilled.spill_stats
    assert spilled.spilled and stats["tiles_written"] > 20 and stats["tiles_read"] > 5
    assert stats["voxels_on_disk"] > spilled.num_voxels / 3
    assert spilled.num_voxels == memory.num_voxels and spilled.num_scans == memory.num_scans
    assert_same_snapshots(memory, spilled)

    # Files: the PLY streamed from the tiles and the npz are the unspilled map's bytes.
    source = TiledMap.open(spilled.save_tiles())
    for horizon in horizons(config):
        write_map_ply(memory.snapshot(horizon), tmp_path / "memory.ply")
        write_map_ply_streamed(source, tmp_path / "tiles.ply", horizon=horizon)
        write_map_ply_streamed(MemoryTiles(memory, 3), tmp_path / "view.ply", horizon=horizon)
        expected = (tmp_path / "memory.ply").read_bytes()
        assert (tmp_path / "tiles.ply").read_bytes() == expected
        assert (tmp_path / "view.ply").read_bytes() == expected
    memory.save_npz(tmp_path / "memory.npz")
    spilled.save_npz(tmp_path / "spilled.npz")
    write_map_npz_streamed(MemoryTiles(memory, 3), tmp_path / "view.npz")
    expected = (tmp_path / "memory.npz").read_bytes()
    assert (tmp_path / "spilled.npz").read_bytes() == expected
    assert (tmp_path / "view.npz").read_bytes() == expected

    # Queries reach tiles on disk; both maps continue identically over new and old ground.
    rng = np.random.default_rng(9)
    points = rng.uniform([-3, -3, -3], [18, 3, 3], size=(3000, 3)).astype(np.float32)
    for horizon in horizons(config):
        (pa, fa), (pb, fb) = memory.query(points, horizon), spilled.query(points, horizon)
        np.testing.assert_array_equal(fa, fb)
        np.testing.assert_array_equal(pa, pb)
    for xyz, probs, stamp in out_and_back(8, seed=1, shift=10.0):
        memory.integrate(xyz, probs, stamp + 10_000)
        spilled.integrate(xyz, probs, stamp + 10_000)
    assert_same_snapshots(memory, spilled)


def test_memory_stays_bounded_on_a_long_flight(tmp_path: Path) -> None:
    config = MapConfig(horizon_scans=2, voxel_size=0.5, tile_size=2.0, working_radius=4.0)
    voxel_map = SemanticVoxelMap(C, config, spill_dir=tmp_path / "tiles")
    rng = np.random.default_rng(2)
    resident = []
    for k in range(60):  # straight over new ground, 1 m per scan
        xyz = (np.array([k, 0.0, 0.0]) + rng.uniform(-2.5, 2.5, (300, 3))).astype(np.float32)
        voxel_map.integrate(xyz, rng.dirichlet(np.ones(C), 300).astype(np.float32), k)
        resident.append(voxel_map.spill_stats["voxels_in_memory"])
    assert voxel_map.num_voxels > 3 * max(resident[30:])
    assert max(resident[30:]) < 1.3 * max(resident[:15])
    assert voxel_map.spill_stats["tiles_read"] == 0  # it never came back


def test_tiles_in_the_window_stay_in_memory(tmp_path: Path) -> None:
    # A radius of zero metres would spill everything but the window's tiles.
    config = MapConfig(horizon_scans=5, voxel_size=0.5, tile_size=2.0, working_radius=1e-9)
    scans = out_and_back(16)
    spilled = build(config, scans, tmp_path / "tiles")
    memory = build(config, scans, None)
    assert spilled.spilled
    assert_same_snapshots(memory, spilled)


def test_a_short_flight_does_not_spill(tmp_path: Path) -> None:
    spilled = build(MapConfig(), out_and_back(12), tmp_path / "tiles")
    assert not spilled.spilled and not (tmp_path / "tiles").exists()
    assert spilled.spill_stats["tiles_written"] == 0
    assert build(MapConfig(working_radius=0.0), out_and_back(4), tmp_path / "x").spill_dir is None


def test_storage_settings_stay_out_of_files_and_merges(tmp_path: Path) -> None:
    from semfuse_cli.mapping import merge_maps

    a = build(MapConfig(tile_size=8.0), out_and_back(6), None)
    b = build(MapConfig(working_radius=10.0), out_and_back(6, seed=1), None)
    a.save_npz(tmp_path / "a.npz")
    b.save_npz(tmp_path / "b.npz")
    loaded = SemanticVoxelMap.load_npz(tmp_path / "a.npz")
    assert loaded.config == MapConfig()  # the defaults: not stored
    assert merge_maps(a, b).num_voxels >= a.num_voxels


def test_spill_folder_must_be_new_or_empty(tmp_path: Path) -> None:
    (tmp_path / "full").mkdir()
    (tmp_path / "full" / "other.txt").write_text("x")
    (tmp_path / "file").write_text("x")
    for folder in ("full", "file"):
        with pytest.raises(MapFileError, match="new or empty folder"):
            SemanticVoxelMap(C, MapConfig(), spill_dir=tmp_path / folder)


def test_damaged_or_missing_tiles_are_clear_errors(tmp_path: Path) -> None:
    config = CONFIGS[0]
    spilled = build(config, out_and_back(24), tmp_path / "tiles")
    folder = spilled.save_tiles()
    tile = sorted(folder.glob("*_*_*.npz"))[0]
    tile.write_bytes(tile.read_bytes()[:100])
    with pytest.raises(MapFileError, match=r"no readable \.npz"):
        write_map_ply_streamed(TiledMap.open(folder), tmp_path / "x.ply")
    tile.unlink()
    with pytest.raises(MapFileError, match="is missing"):
        write_map_ply_streamed(TiledMap.open(folder), tmp_path / "x.ply")
    assert not (tmp_path / "x.ply").exists()
    (folder / "manifest.npz").unlink()
    with pytest.raises(MapFileError, match="holds no tiled map"):
        TiledMap.open(folder)


def test_a_foreign_tile_is_refused(tmp_path: Path) -> None:
    spilled = build(CONFIGS[0], out_and_back(24), tmp_path / "tiles")
    folder = spilled.save_tiles()
    first, second = sorted(folder.glob("*_*_*.npz"))[:2]
    second.write_bytes(first.read_bytes())  # another tile's content under this name
    with pytest.raises(MapFileError, match="does not fit its map"):
        write_map_npz_streamed(TiledMap.open(folder), tmp_path / "x.npz")


# ----------------------------------------------------------------------------- merges


@pytest.mark.parametrize("config", [CONFIGS[0], CONFIGS[1], CONFIGS[3]])
def test_tiled_merge_equals_the_merge_in_memory(tmp_path: Path, config: MapConfig) -> None:
    from semfuse_cli.mapping import merge_maps
    from semfuse_cli.mapping.merge_tiles import merge_tiled_maps

    flights = [out_and_back(20, seed=s, shift=2.0 * s) for s in range(3)]
    memory = [build(config, f, None) for f in flights]
    tiled = [
        TiledMap.open(build(config, f, tmp_path / f"t{i}").save_tiles())
        for i, f in enumerate(flights)
    ]
    ab = merge_tiled_maps(tiled[0], tiled[1], tmp_path / "ab")
    mixed = merge_tiled_maps(MemoryTiles(memory[0]), tiled[1], tmp_path / "mixed")
    abc = merge_tiled_maps(ab, tiled[2], tmp_path / "abc")  # a merged map merges on
    expected_ab, expected_abc = merge_maps(memory[0], memory[1]), None
    expected_abc = merge_maps(expected_ab, memory[2])
    for horizon in horizons(config):
        write_map_ply(expected_ab.snapshot(horizon), tmp_path / "ab.ply")
        for merged in (ab, mixed):
            write_map_ply_streamed(merged, tmp_path / "tiled.ply", horizon=horizon)
            assert (tmp_path / "tiled.ply").read_bytes() == (tmp_path / "ab.ply").read_bytes()
    for merged, expected in ((ab, expected_ab), (abc, expected_abc)):
        expected.save_npz(tmp_path / "memory.npz")
        write_map_npz_streamed(merged, tmp_path / "tiled.npz")
        assert (tmp_path / "tiled.npz").read_bytes() == (tmp_path / "memory.npz").read_bytes()


def test_tiled_merge_errors(tmp_path: Path) -> None:
    from semfuse_cli.mapping import MapMergeError, merge_maps
    from semfuse_cli.mapping.merge_tiles import merge_tiled_maps

    spilled = build(CONFIGS[0], out_and_back(24), tmp_path / "tiles")
    source = TiledMap.open(spilled.save_tiles())
    other = MemoryTiles(build(CONFIGS[0], out_and_back(4), None), tile_voxels=2)
    with pytest.raises(MapMergeError, match="6- and 2-voxel tiles"):
        merge_tiled_maps(source, other, tmp_path / "m")
    different = MemoryTiles(build(CONFIGS[2], out_and_back(4), None))
    with pytest.raises(MapMergeError, match="eviction: 'fold' vs 'drop'"):
        merge_tiled_maps(source, different, tmp_path / "m")
    (tmp_path / "full").mkdir()
    (tmp_path / "full" / "x").write_text("x")
    with pytest.raises(MapFileError, match="new or empty folder"):
        merge_tiled_maps(source, source, tmp_path / "full")
    with pytest.raises(MapMergeError, match="merge_tiled_maps"):
        merge_maps(spilled, spilled)


# ----------------------------------------------------------------------------- settings, files


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"tile_size": 0.1}, "tile_size .* at least one voxel"),
        ({"working_radius": -1.0}, "working_radius must be a finite number"),
        ({"tile_size": float("nan")}, "tile_size must be a finite number"),
        ({"working_radius": True}, "working_radius must be a finite number"),
    ],
)
def test_bad_storage_settings_name_the_key(kwargs: dict[str, object], match: str) -> None:
    from semfuse_cli.mapping import MapConfigError

    with pytest.raises(MapConfigError, match=match):
        MapConfig(**kwargs)  # type: ignore[arg-type]


def test_tile_edge_is_a_whole_number_of_voxels() -> None:
    assert MapConfig().tile_voxels == 64  # 16 m of 0.25 m voxels
    assert MapConfig(voxel_size=0.3, tile_size=16.0).tile_voxels == 53


def test_npz_members_read_row_ranges(tmp_path: Path) -> None:
    from semfuse_cli.mapping._npz_members import NpzMembers

    table = np.arange(60, dtype=np.float32).reshape(20, 3)
    np.savez(tmp_path / "plain.npz", table=table, name=np.array("x"))
    np.savez_compressed(tmp_path / "packed.npz", table=table)
    for file in ("plain.npz", "packed.npz"):
        with NpzMembers(tmp_path / file) as npz:
            np.testing.assert_array_equal(npz.read("table", 3, 7), table[3:7])
            np.testing.assert_array_equal(npz.read("table", 18), table[18:])
            assert npz.shape("table") == (20, 3)
    with NpzMembers(tmp_path / "plain.npz") as npz:
        assert str(npz.read("name")) == "x"
        with pytest.raises(KeyError):
            npz.read("other")


def test_export_command_streams_a_spilled_run(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from semfuse_cli.cli import main
    from semfuse_cli.export import RunFolder, write_json_atomic
    from semfuse_cli.taxonomy import load_taxonomy

    classes = load_taxonomy().num_classes
    rng = np.random.default_rng(4)
    run = RunFolder(tmp_path / "run")
    spilled = SemanticVoxelMap(classes, CONFIGS[0], spill_dir=run.map_dir / "tiles")
    memory = SemanticVoxelMap(classes, CONFIGS[0])
    for xyz, _, stamp in out_and_back(24):
        probs = rng.dirichlet(np.full(classes, 0.3), size=xyz.shape[0]).astype(np.float32)
        spilled.integrate(xyz, probs, stamp)
        memory.integrate(xyz, probs, stamp)
    assert spilled.spilled
    spilled.save_tiles()
    write_json_atomic(run.file("run.json"), {"status": "complete"})  # a finished run
    memory.save_npz(tmp_path / "memory.npz")
    for args in (["--format", "npz"], ["--horizon", "short", "--position", "mean"]):
        out = tmp_path / ("map.npz" if "npz" in args else "map.ply")
        with pytest.raises(SystemExit) as done:
            main(["export", "map", str(run.root), *args, "-o", str(out)])
        assert done.value.code == 0
    assert (tmp_path / "map.npz").read_bytes() == (tmp_path / "memory.npz").read_bytes()
    write_map_ply(
        memory.snapshot("short"), tmp_path / "memory.ply", colors=load_taxonomy().colors,
        position="mean", class_names=load_taxonomy().names,
    )  # fmt: skip
    assert (tmp_path / "map.ply").read_bytes() == (tmp_path / "memory.ply").read_bytes()
    assert "short horizon" in capsys.readouterr().out
    (run.map_dir / "tiles" / "manifest.npz").write_bytes(b"broken")
    with pytest.raises(SystemExit) as done:
        main(["export", "map", str(run.root), "-o", str(tmp_path / "x.ply")])
    assert done.value.code == 2
    assert "is no readable .npz file" in capsys.readouterr().err


def test_a_stray_return_does_not_touch_every_tile_of_its_box(tmp_path: Path) -> None:
    from semfuse_cli.mapping._spill import MAX_BOX_TILES

    scans = out_and_back(30)
    xyz, probs, stamp = scans[10]
    scans[10] = (np.vstack([xyz, [[3000.0, 0.0, 0.0]]]).astype(np.float32),
                 np.vstack([probs, probs[:1]]), stamp)  # fmt: skip
    spilled = build(CONFIGS[0], scans, tmp_path / "tiles")
    assert spilled._working is not None and spilled._working.codes.shape[0] < MAX_BOX_TILES
    assert_same_snapshots(build(CONFIGS[0], scans, None), spilled)


def test_streams_cut_the_map_into_blocks_and_chunks(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    from semfuse_cli.mapping import stream
    from semfuse_cli.mapping._keys import unpack

    monkeypatch.setattr("semfuse_cli.mapping.stream.BLOCK_ROWS", 50)
    source = TiledMap.open(build(CONFIGS[0], out_and_back(30), tmp_path / "tiles").save_tiles())
    blocks = list(stream.key_blocks(source, ()))
    keys = np.concatenate([b["keys"] for b in blocks])
    assert len(blocks) > 20
    for block in blocks:  # at most 50 voxels, or one x-plane
        planes = np.unique(unpack(block["keys"])[:, 0])
        assert block["keys"].shape[0] <= 50 or planes.shape[0] == 1
    assert keys.shape[0] == source.num_voxels and bool(np.all(keys[1:] > keys[:-1]))


def test_an_empty_map_streams_to_empty_files(tmp_path: Path) -> None:
    empty = SemanticVoxelMap(C, CONFIGS[0])
    write_map_ply(empty.snapshot("long"), tmp_path / "memory.ply")
    write_map_ply_streamed(MemoryTiles(empty), tmp_path / "view.ply")
    assert (tmp_path / "view.ply").read_bytes() == (tmp_path / "memory.ply").read_bytes()
    empty.save_npz(tmp_path / "memory.npz")
    write_map_npz_streamed(MemoryTiles(empty), tmp_path / "view.npz")
    assert (tmp_path / "view.npz").read_bytes() == (tmp_path / "memory.npz").read_bytes()


def test_tiles_without_voxels_leave_memory_without_a_file(tmp_path: Path) -> None:
    from semfuse_cli.mapping import _tiles

    rng = np.random.default_rng(5)
    voxel_map = SemanticVoxelMap(C, CONFIGS[0], spill_dir=tmp_path / "tiles")
    corners = np.array([[0.0, 0.0, 0.0], [12.0, 12.0, 12.0]])  # a box of mostly empty tiles
    xyz = (corners[rng.integers(0, 2, 200)] + rng.uniform(-1, 1, (200, 3))).astype(np.float32)
    voxel_map.integrate(xyz, rng.dirichlet(np.ones(C), 200).astype(np.float32), 0)
    working = voxel_map._working
    assert working is not None
    full = np.unique(_tiles.tile_codes(voxel_map._store["keys"][: voxel_map._store.size], 6))
    empty = np.setdiff1d(working.codes, full)
    assert empty.size > 20
    working.spill(empty, voxel_map._store, voxel_map._index, voxel_map._window)
    assert not voxel_map.spilled and not (tmp_path / "tiles").exists()
    assert int(working.resident.sum()) == working.codes.shape[0] - empty.shape[0]
