"""The semantic MCAP writer, the export target rule, the frame index and the Rerun export
(against a stand-in ``rerun`` module: rerun-sdk is an optional extra, not installed here)."""

from __future__ import annotations

import struct
import sys
import types
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory

from semfuse_cli.errors import ConfigError
from semfuse_cli.export import (
    ExportFileError,
    ExportInputError,
    FrameIndex,
    RunFolder,
    RunFolderError,
    SemanticMcapWriter,
    check_export_target,
    read_frame_index,
)
from semfuse_cli.export.run_contents import CloudItem, PoseItem, RunContents, timeline
from semfuse_cli.export.semantic_mcap import packed_rgb
from semfuse_cli.frames import Detections, PoseStamped, Transform
from semfuse_cli.pipeline.config import ProcessConfig
from semfuse_cli.taxonomy import load_taxonomy

TAX = load_taxonomy()


def _messages(path: Path) -> Iterator[tuple[str, Any]]:
    with path.open("rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        for _, channel, _, decoded in reader.iter_decoded_messages():
            yield channel.topic, decoded


def _writer(path: Path) -> SemanticMcapWriter:
    return SemanticMcapWriter(path, class_names=TAX.names, colors=TAX.colors)


def test_packed_rgb_is_pcl_float_of_0x00rrggbb() -> None:
    packed = packed_rgb(np.array([[1, 2, 3], [255, 128, 0]], np.uint8))
    assert packed.dtype == np.float32
    assert packed.view(np.uint32).tolist() == [0x010203, 0xFF8000]
    # little-endian bytes b, g, r, 0: what RViz and Foxglove unpack
    assert packed[:1].tobytes() == bytes([3, 2, 1, 0])


def test_writer_messages_decode_with_their_values(tmp_path: Path) -> None:
    path = tmp_path / "s.mcap"
    xyz = np.array([[1.0, 2.0, 3.0], [4.0, 5.0, 6.0]], np.float32)
    labels = np.array([9, 255], np.uint8)
    dets = Detections(
        7, "cam", np.array([[10, 20, 30, 60]], np.float32), np.array([9]), np.array([0.875])
    )
    with _writer(path) as out:
        out.static_transforms(5, [Transform(5, "base_link", "lidar", np.eye(4), True)])
        out.cloud(7, "map", xyz, labels, np.array([0.0, 1.0], np.float32))
        out.detections("rgb", dets)
        out.pose(PoseStamped(7, "map", "base_link", np.eye(4)))
    found = dict(_messages(path))
    cloud = found["/semfuse/cloud"]
    assert (cloud.width, cloud.point_step, cloud.header.frame_id) == (2, 21, "map")
    x, y, z, rgb, entropy, label = struct.unpack_from("<3f4sfB", bytes(cloud.data), 0)
    assert (x, y, z, entropy, label) == (1.0, 2.0, 3.0, 0.0, 9)
    r, g, b = (int(v) for v in TAX.colors[9])
    assert rgb == bytes([b, g, r, 0])
    grey = struct.unpack_from("<4s", bytes(cloud.data), 21 + 12)[0]
    assert grey == bytes([128, 128, 128, 0])  # unlabeled
    annotations = found["/semfuse/rgb/detections"]
    (outline,), (tag,) = annotations.points, annotations.labels
    assert [(p.x, p.y) for p in outline.points] == [(10, 20), (30, 20), (30, 60), (10, 60)]
    assert tag.text == "person 0.88" and outline.timestamp.nanosec == 7
    assert found["/tf"].transforms[0].child_frame_id == "base_link"
    assert found["/tf_static"].transforms[0].child_frame_id == "lidar"
    with path.open("rb") as f:
        (meta,) = list(make_reader(f).iter_metadata())
    assert meta.name == "semfuse" and '"person"' in meta.metadata["class_names"]


def test_writer_is_atomic_and_an_error_keeps_the_earlier_file(tmp_path: Path) -> None:
    path = tmp_path / "s.mcap"
    path.write_bytes(b"earlier")
    with pytest.raises(ExportInputError, match=r"scores must have shape \(1, 15\)"), _writer(
        path
    ) as out:  # fmt: skip
        out.cloud(1, "map", np.zeros((1, 3)), np.zeros(1, np.uint8), np.zeros(1, np.float32),
                  scores=np.zeros((1, 3), np.float32))  # fmt: skip
    assert path.read_bytes() == b"earlier" and list(tmp_path.iterdir()) == [path]
    out = _writer(path)
    out.close()
    assert path.read_bytes()[:8] == b"\x89MCAP0\r\n"
    with pytest.raises(ExportFileError, match="is closed"):
        out.pose(PoseStamped(1, "map", "base", np.eye(4)))
    out = _writer(tmp_path / "other.mcap")
    out.abort()
    assert not (tmp_path / "other.mcap").exists()
    with pytest.raises(ExportFileError, match="does not exist"):
        _writer(tmp_path / "missing" / "s.mcap")


def test_export_target_rule(tmp_path: Path) -> None:
    free = tmp_path / "new.mcap"
    assert check_export_target(free, overwrite=False) == free
    free.write_bytes(b"x")
    with pytest.raises(RunFolderError, match="already exists; pass --overwrite"):
        check_export_target(free, overwrite=False)
    assert check_export_target(free, overwrite=True) == free
    with pytest.raises(RunFolderError, match="is a folder"):
        check_export_target(tmp_path, overwrite=True)
    with pytest.raises(RunFolderError, match="does not exist; create it first"):
        check_export_target(tmp_path / "no" / "x.mcap", overwrite=True)
    run = RunFolder(tmp_path / "run")
    with pytest.raises(RunFolderError, match="lies inside the run folder"):
        check_export_target(run.file("semantic.mcap"), overwrite=True)


def test_frame_index_round_trip_and_errors(tmp_path: Path) -> None:
    index = FrameIndex()
    index.add_frame("fused_mask", 10, "cam")
    index.add_frame("fused_mask", 20, "cam")
    boxes = np.array([[1.234, 2, 3, 4]], np.float32)
    index.add_detections("rgb", Detections(10, "cam", boxes, np.array([11]), np.array([0.5])))
    back = read_frame_index(index.write(tmp_path / "f.json"))
    assert back.videos["fused_mask"].stamps_ns == [10, 20]
    (dets,) = back.detections["rgb"]
    assert dets.class_ids.tolist() == [11] and dets.boxes[0, 0] == pytest.approx(1.23)
    (tmp_path / "bad.json").write_text('{"videos": 3}')
    with pytest.raises(ExportInputError, match="is not an image frame index"):
        read_frame_index(tmp_path / "bad.json")
    with pytest.raises(ExportInputError, match="cannot read"):
        read_frame_index(tmp_path / "none.json")


def test_cloud_fields_config_is_validated() -> None:
    cfg = ProcessConfig.from_dict({"output": {"cloud_fields": ["ring", "time", "ring"]}})
    assert cfg.output.cloud_fields == ("ring", "time")
    assert ProcessConfig.from_dict(cfg.to_dict()) == cfg
    with pytest.raises(ConfigError, match=r"'ambient' is not a LiDAR field .* time, ring"):
        ProcessConfig.from_dict({"output": {"cloud_fields": ["ambient"]}})
    with pytest.raises(ConfigError, match=r"output\.cloud_fields must be a list"):
        ProcessConfig.from_dict({"output": {"cloud_fields": "time"}})
    with pytest.raises(ConfigError, match="mcap_map_interval_s must be a number >= 0"):
        ProcessConfig.from_dict({"output": {"mcap_map_interval_s": -1}})


# ------------------------------------------------------------------ Rerun, with a stand-in
class _Recorder:
    """Stands in for rerun.RecordingStream: keeps what was logged at which time."""

    def __init__(self, app: str, recording_id: str) -> None:
        self.logged: list[tuple[str, Any, int | None, bool]] = []
        self.time: int | None = None
        _Recorder.last = self

    last: _Recorder

    def save(self, path: str) -> None:
        self.path = Path(path)
        self.path.write_bytes(b"RRD stand-in")

    def set_time(self, timeline: str, *, timestamp: np.datetime64) -> None:
        assert timeline == "stamp"
        self.time = int(timestamp.astype("datetime64[ns]").astype(np.int64))

    def log(self, entity: str, value: Any, static: bool = False) -> None:
        self.logged.append((entity, value, self.time, static))

    def flush(self) -> None:
        self.flushed = True


def _archetype(name: str) -> type:
    def init(self: Any, *args: Any, **kwargs: Any) -> None:
        self.args, self.kwargs = args, kwargs

    return type(name, (), {"__init__": init})


def _fake_rerun() -> types.ModuleType:
    rr = types.ModuleType("rerun")
    rr.RecordingStream = _Recorder  # type: ignore[attr-defined]
    for name in ("Points3D", "Transform3D", "Quaternion", "EncodedImage", "Boxes2D",
                 "LineStrips3D", "AnnotationContext"):  # fmt: skip
        setattr(rr, name, _archetype(name))
    rr.ViewCoordinates = types.SimpleNamespace(RIGHT_HAND_Z_UP="z-up")  # type: ignore[attr-defined]
    rr.Box2DFormat = types.SimpleNamespace(XYXY="xyxy")  # type: ignore[attr-defined]
    return rr


def test_rerun_export_logs_everything_on_one_timeline(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, run_folder: Path
) -> None:
    from semfuse_cli.export.rerun_export import export_rerun

    monkeypatch.setitem(sys.modules, "rerun", _fake_rerun())
    out = tmp_path / "run.rrd"
    summary = export_rerun(run_folder, out, taxonomy=TAX)
    rec = _Recorder.last
    assert out.read_bytes() == b"RRD stand-in" and rec.flushed
    assert not list(tmp_path.glob(".*.partial"))
    by_entity: dict[str, list[tuple[Any, int | None, bool]]] = {}
    for entity, value, time, static in rec.logged:
        by_entity.setdefault(entity, []).append((value, time, static))
    clouds = by_entity["world/cloud"]
    assert [t for _, t, _ in clouds] == [100, 200]
    assert clouds[0][0].kwargs["class_ids"].tolist() == [9, 255]
    assert [t for _, t, _ in by_entity["world/base"]] == [100, 200]
    assert by_entity["world/trajectory"][0][2] is True
    (context,) = [v for v, _, _ in by_entity["world"] if not isinstance(v, str)]
    assert context.args[0][9] == (9, "person", tuple(int(c) for c in TAX.colors[9]))
    assert summary.counts["CloudItem"] == 2 and summary.map_voxels == 0


# ------------------------------------------------------------------ a tiny run folder
@pytest.fixture
def run_folder(tmp_path: Path) -> Path:
    """A run folder by hand: two clouds, a trajectory, no videos and no map."""
    import json

    from semfuse_cli.export import PoseTrack, RunFolder, write_labeled_cloud, write_trajectory

    run = RunFolder(tmp_path / "run")
    for index, stamp in enumerate((100, 200)):
        write_labeled_cloud(
            run.cloud_path(index, stamp),
            np.zeros((2, 3), np.float32),
            np.array([9, 255], np.uint8),
            None,
            comments=[f"stamp_ns {stamp}", "frame_id map"],
        )
    poses = np.stack([np.eye(4), np.eye(4)])
    poses[1, 0, 3] = 1.0
    track = PoseTrack(np.array([100, 200]), poses, "map", "base_link")
    files = write_trajectory(run.root, track)
    info = {**files, "frame_id": "map", "child_frame_id": "base_link"}
    report = {"input": {"start_ns": 50}, "outputs": {"trajectory": info}}
    (run.root / "run.json").write_text(json.dumps(report))
    return run.root


def test_timeline_merges_by_stamp_clouds_first(run_folder: Path) -> None:
    items = list(timeline(RunContents(run_folder)))
    assert [(type(i).__name__, i.stamp_ns) for i in items] == [
        ("CloudItem", 100),
        ("PoseItem", 100),
        ("CloudItem", 200),
        ("PoseItem", 200),
    ]
    assert isinstance(items[0], CloudItem) and items[0].frame_id == "map"
    assert isinstance(items[3], PoseItem) and items[3].pose.transform[0, 3] == 1.0


def test_run_contents_needs_a_finished_run(tmp_path: Path) -> None:
    from semfuse_cli.export import RunFolder, RunFolderError

    RunFolder(tmp_path / "run")
    with pytest.raises(ExportInputError, match=r"has no readable run\.json"):
        RunContents(tmp_path / "run")
    with pytest.raises(RunFolderError, match="not a semfuse run folder"):
        RunContents(tmp_path)
