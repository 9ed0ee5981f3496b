"""Maps for other tools: LAS/LAZ, the plain npz, GeoJSON objects, WGS84 from NavSatFix, and
the exports of a run whose map spilled to tiles (semantic MCAP, report picture).

The run folders are made by hand: a map of known voxels (two person clusters, a car, a
stray person voxel, road, building, vegetation), a trajectory and ``run.json``.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from numpy.typing import NDArray

from semfuse_cli.cli import main
from semfuse_cli.export import PoseTrack, RunFolder, write_json_atomic, write_trajectory
from semfuse_cli.export.map_las import las_codes
from semfuse_cli.geometry.errors import GeometryError
from semfuse_cli.geometry.geodetic import (
    GeodeticOrigin,
    enu_to_geodetic,
    fit_rigid,
    geodetic_to_enu,
)
from semfuse_cli.mapping import MapConfig, SemanticVoxelMap
from semfuse_cli.taxonomy import load_taxonomy

TAX = load_taxonomy()
C = TAX.num_classes
VOXEL = 0.5
PERSON, CAR, ROAD, BUILDING, VEGETATION = 9, 11, 0, 2, 6
ORIGIN = GeodeticOrigin(50.7274, 7.0878, 61.0)
YAW = np.radians(30.0)
T_ENU_MAP = np.array(
    [
        [np.cos(YAW), -np.sin(YAW), 0.0, 120.0],
        [np.sin(YAW), np.cos(YAW), 0.0, -45.0],
        [0.0, 0.0, 1.0, 3.0],
        [0.0, 0.0, 0.0, 1.0],
    ]
)


def _block(corner: tuple[float, float, float], shape: tuple[int, int, int]) -> NDArray[np.float32]:
    """Voxel centres of a box of ``shape`` voxels from the voxel at ``corner`` (m)."""
    idx = np.stack(np.meshgrid(*[np.arange(n) for n in shape], indexing="ij"), -1).reshape(-1, 3)
    out: NDArray[np.float32] = (np.asarray(corner) + (idx + 0.5) * VOXEL).astype(np.float32)
    return out


def _scores(label: int, n: int) -> NDArray[np.float32]:
    scores = np.full((n, C), 0.1 / (C - 1), np.float32)
    scores[:, label] = 0.9
    return scores


#: (label, corner, shape, stamps): the hand-made scene.
SCENE = [
    (PERSON, (2.0, 2.0, 0.0), (2, 2, 3), (1_000_000_000, 2_000_000_000)),  # person A, 12
    (PERSON, (10.0, 0.0, 0.0), (1, 1, 3), (2_000_000_000,)),  # person B, 3 voxels
    (PERSON, (20.0, 20.0, 5.0), (1, 1, 1), (3_000_000_000,)),  # a stray voxel: noise
    (CAR, (-5.0, 5.0, 0.0), (4, 2, 2), (3_000_000_000, 4_000_000_000)),  # car, 16
    (ROAD, (-6.0, -6.0, -1.0), (10, 4, 1), (1_000_000_000,)),  # 40
    (BUILDING, (14.0, -4.0, 0.0), (2, 1, 5), (4_000_000_000,)),  # 10
    (VEGETATION, (0.0, -8.0, 0.0), (1, 1, 4), (4_000_000_000,)),  # 4
]
EXPECTED_COUNTS = {PERSON: 16, CAR: 16, ROAD: 40, BUILDING: 10, VEGETATION: 4}


def _build(config: MapConfig, spill_dir: Path | None = None) -> SemanticVoxelMap:
    """One scan per scene item and stamp (stamp + item index ns): local scans far apart,
    so a tiled map spills."""
    voxel_map = SemanticVoxelMap(C, config, spill_dir=spill_dir)
    scans = sorted((s + k, k) for k, (*_, stamps) in enumerate(SCENE) for s in stamps)
    for stamp, k in scans:
        label, corner, shape, _ = SCENE[k]
        xyz = _block(corner, shape)
        voxel_map.integrate(xyz, _scores(label, len(xyz)), stamp)
    return voxel_map


def _track() -> PoseTrack:
    """A turn in the map frame at the scan stamps (not on one line: the fit needs that)."""
    stamps = np.arange(1, 5, dtype=np.int64) * 1_000_000_000
    poses = np.stack([np.eye(4)] * 4)
    poses[:, :3, 3] = [[0.0, 0.0, 10.0], [8.0, 0.0, 10.0], [8.0, 6.0, 11.0], [0.0, 9.0, 10.0]]
    return PoseTrack(stamps, poses, "map", "base_link")


def _gnss_log(path: Path, track: PoseTrack) -> Path:
    """An MCAP with a NavSatFix every 0.25 s along ``track`` (positions by T_ENU_MAP)."""
    from semfuse_cli.logs import encode
    from semfuse_cli.logs.write import open_writer

    at = np.arange(track.stamps_ns[0], track.stamps_ns[-1] + 1, 250_000_000)
    xyz = np.stack([np.interp(at, track.stamps_ns, track.poses[:, a, 3]) for a in range(3)], axis=1)
    enu = xyz @ T_ENU_MAP[:3, :3].T + T_ENU_MAP[:3, 3]
    fixes = enu_to_geodetic(enu, ORIGIN)
    with open_writer(path) as writer:
        for stamp, (lat, lon, h) in zip(at.tolist(), fixes, strict=True):
            msg = encode.navsat_fix(stamp, "gnss", lat, lon, h)
            writer.write("/gnss/fix", "sensor_msgs/msg/NavSatFix", stamp, msg)
    return path


def _run(tmp_path: Path, *, spilled: bool, log: Path | None = None) -> Path:
    run = RunFolder(tmp_path / ("spilled" if spilled else "run"))
    if spilled:
        config = MapConfig(voxel_size=VOXEL, horizon_scans=2, tile_size=3.0, working_radius=3.0)
        voxel_map = _build(config, run.map_dir / "tiles")
        assert voxel_map.spilled
        voxel_map.save_tiles()
    else:
        _build(MapConfig(voxel_size=VOXEL, horizon_scans=2)).save_npz(
            run.map_path("semantic_map.npz")
        )
    track = _track()
    info = {**write_trajectory(run.root, track), "frame_id": "map", "child_frame_id": "base_link"}
    report = {
        "status": "complete",
        "input": {"files": [str(log or tmp_path / "absent.mcap")], "start_ns": 0},
        "outputs": {"trajectory": info},
    }
    write_json_atomic(run.file("run.json"), report)
    return run.root


def _cli(args: list[str | Path], capsys: pytest.CaptureFixture[str]) -> tuple[int, str, str]:
    with pytest.raises(SystemExit) as done:
        main([str(a) for a in args])
    out = capsys.readouterr()
    return int(done.value.code or 0), out.out, out.err


# ----------------------------------------------------------------------------- LAS


@pytest.mark.parametrize("spilled", [False, True])
@pytest.mark.parametrize("fmt", ["las", "laz"])
def test_las_reads_back_with_laspy_with_its_classification_counts(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], fmt: str, spilled: bool
) -> None:
    laspy = pytest.importorskip("laspy")
    run = _run(tmp_path, spilled=spilled)
    out = tmp_path / f"map.{fmt}"
    code, text, err = _cli(["export", "map", run, "--format", fmt, "-o", out], capsys)
    assert code == 0, err
    assert f"wrote {out} ({sum(EXPECTED_COUNTS.values())} voxels, long horizon)" in text
    las = laspy.read(out)
    assert las.header.version.minor == 4 and las.header.point_format.id == 7
    found = dict(zip(*np.unique(np.asarray(las.classification), return_counts=True), strict=True))
    # ASPRS codes where LAS has one, 64 + class id for the others; the stray voxel is a
    # person too.
    assert found == {11: 40, 6: 10, 5: 4, 64 + PERSON: 16, 64 + CAR: 16}
    np.testing.assert_array_equal(las_codes(TAX.names)[np.asarray(las.label)], las.classification)
    assert np.all((las.entropy >= 0) & (las.entropy <= 1))
    np.testing.assert_allclose(np.asarray(las.probability).min(), 0.9, atol=0.05)
    assert set(np.round(np.asarray(las.x) / VOXEL - 0.5, 6) % 1) == {0.0}  # voxel centres
    car = np.asarray(las.label) == CAR
    assert np.asarray(las.red)[car][0] == int(TAX.colors[CAR][0]) * 257
    if fmt == "laz":
        assert out.read_bytes()[:4] == b"LASF"


def test_las_codes_table() -> None:
    codes = las_codes(TAX.names)
    by_name = {name: int(codes[i]) for i, name in enumerate(TAX.names)}
    assert by_name["road"] == 11 and by_name["building"] == 6 and by_name["water"] == 9
    assert by_name["terrain"] == 2 and by_name["vegetation"] == 5
    assert by_name["person"] == 73 and by_name["car"] == 75 and by_name["bicycle"] == 74
    assert int(codes[255]) == 1  # unlabeled: unclassified
    assert len(set(by_name.values())) == C  # every class its own code
    from semfuse_cli.export import ExportInputError

    with pytest.raises(ExportInputError, match="do not fit LAS's user codes"):
        las_codes([f"c{i}" for i in range(200)])


# ----------------------------------------------------------------------------- npz-plain


@pytest.mark.parametrize("spilled", [False, True])
def test_plain_npz_loads_with_numpy_alone(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], spilled: bool
) -> None:
    run = _run(tmp_path, spilled=spilled)
    out = tmp_path / "plain.npz"
    code, _, err = _cli(["export", "map", run, "--format", "npz-plain", "-o", out], capsys)
    assert code == 0, err
    with np.load(out, allow_pickle=False) as npz:
        data = {k: npz[k] for k in npz.files}
    assert "wgs84" not in data  # the log is not there: no GNSS
    assert all(v.dtype != object for v in data.values())
    names = list(data["class_names"])
    assert names == list(TAX.names) and float(data["voxel_size"]) == VOXEL
    assert str(data["frame"]) == "map" and str(data["horizon"]) == "long"
    v = data["centers"].shape[0]
    assert v == sum(EXPECTED_COUNTS.values())
    assert data["probabilities"].shape == (v, C) and data["labels"].shape == (v,)
    np.testing.assert_allclose(data["probabilities"].sum(axis=1), 1.0, rtol=1e-5)
    np.testing.assert_array_equal(data["probabilities"].argmax(axis=1), data["labels"])
    counts = np.bincount(data["labels"], minlength=C)
    assert {i: int(counts[i]) for i in EXPECTED_COUNTS} == EXPECTED_COUNTS
    assert data["entropy"].max() <= 1.0 and data["first_ns"].min() == 1_000_000_000


# ----------------------------------------------------------------------------- objects


def test_objects_match_the_hand_made_clusters(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    run = _run(tmp_path, spilled=False)
    out = tmp_path / "objects.geojson"
    code, text, err = _cli(["export", "objects", run, "-o", out, "--min-voxels", "3"], capsys)
    assert code == 0, err
    assert "2 person, 1 car" in text and "no WGS84 coordinates" in text
    collection = json.loads(out.read_text())
    assert collection["type"] == "FeatureCollection" and collection["semfuse:frame"] == "map"
    props = [f["properties"] for f in collection["features"]]
    assert [(p["class"], p["voxels"]) for p in props] == [
        ("person", 12),
        ("person", 3),
        ("car", 16),
    ]
    person_a, person_b, car = props
    np.testing.assert_allclose(person_a["center"], [2.5, 2.5, 0.75])
    np.testing.assert_allclose(person_a["size"], [1.0, 1.0, 1.5])
    np.testing.assert_allclose(car["center"], [-4.0, 5.5, 0.5])
    np.testing.assert_allclose(car["size"], [2.0, 1.0, 1.0])
    assert (person_a["first_seen_ns"], person_a["last_seen_ns"]) == (1_000_000_000, 2_000_000_000)
    assert person_b["first_seen"] == "1970-01-01T00:00:02.000Z"
    assert (car["first_seen_ns"], car["last_seen_ns"]) == (3_000_000_003, 4_000_000_003)
    assert 0.85 < person_a["probability"] <= 1.0
    geometry = collection["features"][2]["geometry"]
    assert geometry == {"type": "Point", "coordinates": car["center"]}
    # By default an object has 10 voxels or more: person B (3) is left out.
    code, text, _ = _cli(["export", "objects", run, "-o", tmp_path / "default.geojson"], capsys)
    assert code == 0 and "1 person, 1 car" in text
    # The stray voxel is an object of its own with --min-voxels 1.
    code, _, err = _cli(
        ["export", "objects", run, "-o", out, "--min-voxels", "1", "--classes", "person"], capsys
    )
    assert code == 2 and "already exists; pass --overwrite" in err
    code, text, _ = _cli(
        ["export", "objects", run, "-o", out, "--min-voxels", "1", "--classes", "person",
         "--overwrite"],
        capsys,
    )  # fmt: skip
    assert code == 0 and "3 person" in text


def test_objects_errors(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    run = _run(tmp_path, spilled=False)
    code, _, err = _cli(
        ["export", "objects", run, "-o", tmp_path / "o.json", "--classes", "cat"], capsys
    )
    assert code == 2 and "unknown object class cat; choose from road" in err
    (run / "map" / "semantic_map.npz").unlink()
    code, _, err = _cli(["export", "objects", run, "-o", tmp_path / "o.json"], capsys)
    assert code == 2 and "holds no map" in err
    assert not (tmp_path / "o.json").exists()


def test_objects_from_a_spilled_map_equal_those_in_memory(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    runs = [_run(tmp_path, spilled=s) for s in (False, True)]
    outs = [tmp_path / "a.geojson", tmp_path / "b.geojson"]
    for run, out in zip(runs, outs, strict=True):
        assert _cli(["export", "objects", run, "-o", out], capsys)[0] == 0
    assert json.loads(outs[0].read_text()) == json.loads(outs[1].read_text())


# ----------------------------------------------------------------------------- WGS84


def test_geodetic_round_trip_and_rigid_fit() -> None:
    rng = np.random.default_rng(1)
    enu = rng.uniform(-3000, 3000, (50, 3))
    back = geodetic_to_enu(enu_to_geodetic(enu, ORIGIN), ORIGIN)
    np.testing.assert_allclose(back, enu, atol=1e-6)
    src = rng.uniform(-20, 20, (30, 3))
    transform, rms = fit_rigid(src, src @ T_ENU_MAP[:3, :3].T + T_ENU_MAP[:3, 3])
    np.testing.assert_allclose(transform, T_ENU_MAP, atol=1e-9)
    assert rms < 1e-9
    with pytest.raises(GeometryError, match="lie on a line"):
        fit_rigid(np.outer(np.arange(5.0), [1, 0, 0]), np.outer(np.arange(5.0), [0, 1, 0]))
    with pytest.raises(GeometryError, match="at least 3 matching point pairs"):
        fit_rigid(src[:2], src[:2])


def test_wgs84_round_trip_through_a_log_with_navsatfix(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    log = _gnss_log(tmp_path / "flight.mcap", _track())
    run = _run(tmp_path, spilled=False, log=log)
    out = tmp_path / "objects.geojson"
    code, text, err = _cli(["export", "objects", run, "-o", out], capsys)
    assert code == 0, err
    assert "WGS84 from 13 fixes of /gnss/fix (RMS 0.00 m)" in text
    collection = json.loads(out.read_text())
    assert collection["semfuse:frame"] == "WGS84"
    ref = collection["semfuse:georeference"]
    assert ref["fixes"] == 13 and ref["rms_m"] < 1e-3
    for feature in collection["features"]:
        centre = np.asarray(feature["properties"]["center"])
        expected = enu_to_geodetic(T_ENU_MAP[:3, :3] @ centre + T_ENU_MAP[:3, 3], ORIGIN)[0]
        lon, lat, height = feature["geometry"]["coordinates"]
        np.testing.assert_allclose([lat, lon], expected[:2], atol=1e-8)  # ~1 mm
        assert abs(height - expected[2]) < 1e-2
    plain = tmp_path / "plain.npz"
    code, _, err = _cli(["export", "map", run, "--format", "npz-plain", "-o", plain, "-v"], capsys)
    assert code == 0, err
    with np.load(plain, allow_pickle=False) as npz:
        wgs84, centers = npz["wgs84"], npz["centers"]
        first_fix = enu_to_geodetic(
            T_ENU_MAP[:3, :3] @ _track().poses[0, :3, 3] + T_ENU_MAP[:3, 3], ORIGIN
        )
        np.testing.assert_allclose(npz["enu_origin"], first_fix[0], atol=1e-9)
    expected = enu_to_geodetic(centers @ T_ENU_MAP[:3, :3].T + T_ENU_MAP[:3, 3], ORIGIN)
    np.testing.assert_allclose(wgs84[:, :2], expected[:, :2], atol=1e-8)


def test_too_few_fixes_is_a_clear_error(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    track = _track()
    short = PoseTrack(track.stamps_ns[:2] + 10_000_000_000, track.poses[:2], "map", "base_link")
    log = _gnss_log(tmp_path / "flight.mcap", short)  # fixes after the trajectory ends
    run = _run(tmp_path, spilled=False, log=log)
    code, _, err = _cli(["export", "objects", run, "-o", tmp_path / "o.geojson"], capsys)
    assert code == 2 and "has 0 GNSS fixes inside the trajectory's time span" in err


# ----------------------------------------------------------------------------- spilled run


def test_a_spilled_run_exports_to_mcap_and_has_a_report_picture(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    from semfuse_cli.export.report_html import write_run_report

    run = _run(tmp_path, spilled=True)
    assert not (run / "map" / "semantic_map.npz").exists()
    out = tmp_path / "semantic.mcap"
    code, text, err = _cli(["export", "mcap", run, "-o", out], capsys)
    assert code == 0, err
    assert f"map of {sum(EXPECTED_COUNTS.values())} voxels" in text
    with out.open("rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        maps = [m for _, ch, _, m in reader.iter_decoded_messages() if ch.topic == "/semfuse/map"]
    (cloud,) = maps
    names = [field.name for field in cloud.fields]
    assert names == ["x", "y", "z", "rgb", "probability", "entropy", "label"]
    labels = np.frombuffer(bytes(cloud.data), np.uint8).reshape(-1, cloud.point_step)[:, -1]
    assert {i: int(n) for i, n in enumerate(np.bincount(labels)) if n} == EXPECTED_COUNTS
    page = write_run_report(run, taxonomy=TAX).read_text()
    assert f"{sum(EXPECTED_COUNTS.values())} voxels of 0.5 m" in page
    assert 'alt="top-down' in page or "data:image/png;base64," in page
