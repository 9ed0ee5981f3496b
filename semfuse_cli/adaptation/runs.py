"""The processed runs ``semfuse adapt`` learns from, and the scans behind their clouds.

A run's clouds hold the fused labels but not the range-image structure (rows and columns)
the LiDAR network reads. ``adapt`` re-reads the organized scans from the run's log
(``run.json`` names the files and the LiDAR topic) and maps every cloud point back to its
scan point:

* a cloud is matched to its scan by the stamp in its file name
  (``clouds/scan_<index>_<stamp_ns>.ply``: the scan's header stamp plus the run's
  ``sync.lidar.offset_ns``);
* a cloud holds the scan's valid returns in scan order (the cloud path keeps
  ``np.flatnonzero(scan.valid)``), so cloud point ``k`` is scan point ``valid[k]``. This is
  checked, not assumed: the counts must agree and the cloud's ``range`` property must equal
  the scan's ranges of those points; otherwise the run is refused.

Example::

    run = open_adapt_run(Path("runs/f1"))
    for cloud_file, scan in paired_scans(run):
        record = read_cloud(cloud_file.path)
        check_pairing(record, scan, cloud_file)
"""

from __future__ import annotations

import re
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from semfuse_cli._arrays import F32, U8, Array, Bool, Index
from semfuse_cli.adaptation.errors import AdaptationError
from semfuse_cli.export import open_finished_run, read_labeled_cloud
from semfuse_cli.frames import LidarScan
from semfuse_cli.geometry import point_ranges
from semfuse_cli.io.mapping_files import FileWording, read_json_object
from semfuse_cli.logs import decode_message, open_log
from semfuse_cli.models.lidar_input import ChannelStatistics
from semfuse_cli.models.manifest import LIDAR_CHANNELS
from semfuse_cli.pipeline.config import load_process_config

_CLOUD_RE = re.compile(r"^scan_(\d+)_(\d+)\.ply$")
# Ranges are written as float32 of the same computation: any difference above this is
# another scan.
_RANGE_TOLERANCE_M = 1e-3


@dataclass(frozen=True, slots=True)
class CloudFile:
    """One labeled cloud of a run: its file, scan index and stamp (from the name)."""

    path: Path
    index: int
    stamp_ns: int


@dataclass(frozen=True, slots=True)
class AdaptRun:
    """A finished run folder, as ``adapt`` reads it.

    Attributes:
        root: the run folder.
        log_files: the processed log (one file, split ROS 1 bags, or a ROS 2 bag folder).
        lidar_topic: the LiDAR topic the run processed.
        lidar_offset_ns: the run's ``sync.lidar.offset_ns`` (added to the header stamps).
        w_img: the run's ``fusion.cloud.w_img`` (the image's weight in Eq. 2).
        points_in_fov: valid points a camera saw, over the whole run (``run.json``).
        clouds: the cloud files in scan order.
        adaptation: the LiDAR channel statistics ``process`` adapted the normalization to
            (``run.json``'s ``lidar_adaptation``), or None.
        warning: why the run is usable but worth a note (interrupted), or None.
    """

    root: Path
    log_files: tuple[Path, ...]
    lidar_topic: str
    lidar_offset_ns: int
    w_img: float
    points_in_fov: int
    clouds: tuple[CloudFile, ...]
    adaptation: ChannelStatistics | None = None
    warning: str | None = None

    @property
    def name(self) -> str:
        return self.root.name

    @property
    def log_name(self) -> str:
        return str(self.log_files[0]) if len(self.log_files) == 1 else str(list(self.log_files))


@dataclass(frozen=True, slots=True, eq=False)
class CloudRecord:
    """What ``adapt`` reads of one cloud (``(N,)`` arrays, one entry per valid return).

    Attributes:
        xyz: ``(N, 3) float32`` points (the map frame when the run had odometry).
        labels: fused labels (255 unlabeled).
        label_lidar: the LiDAR network's labels (adapted normalization), or None.
        label_image: the cameras' labels (255 outside their view), or None.
        entropy: ``float32`` normalized entropy of the fused scores.
        in_fov: ``bool``, seen by a camera.
        range_m: ``float32`` range from the sensor.
        scores: ``(N, C) float32`` fused scores, or None when the run wrote none.
        frame_id: the frame of ``xyz`` (header comment ``frame_id``), or None.
    """

    xyz: F32
    labels: U8
    label_lidar: U8 | None
    label_image: U8 | None
    entropy: F32
    in_fov: Bool
    range_m: F32
    scores: F32 | None
    frame_id: str | None

    @property
    def num_points(self) -> int:
        return int(self.xyz.shape[0])


@dataclass(frozen=True, slots=True)
class LidarGeometry:
    """The beams and columns of a run's LiDAR: the organized shape, or the number of rings
    (columns None) of an unorganized scan, or neither (an unorganized scan without rings)."""

    beams: int | None
    columns: int | None

    def describe(self) -> str:
        if self.beams is None:
            return "unorganized, no ring field"
        if self.columns is None:
            return f"{self.beams} beams, unorganized"
        return f"{self.beams} beams x {self.columns} columns"


def lidar_geometry(scan: LidarScan) -> LidarGeometry:
    """The geometry of one scan (see :class:`LidarGeometry`)."""
    if scan.shape is not None:
        return LidarGeometry(int(scan.shape[0]), int(scan.shape[1]))
    if scan.ring is not None and scan.num_points:
        return LidarGeometry(int(np.unique(scan.ring).size), None)
    return LidarGeometry(None, None)


def open_adapt_run(path: Path) -> AdaptRun:
    """A finished run folder with a LiDAR topic, clouds and a readable config.

    Raises:
        RunFolderError: not a run folder, or its run failed or never finished.
        AdaptationError: no LiDAR topic, no clouds, or a run report without its inputs.
    """
    folder, warning = open_finished_run(path, "adapt")
    report = _read_json(folder.file("run.json"))
    files = _get(report, "input", "files")
    topic = _get(report, "topics", "lidar")
    if not isinstance(files, list) or not files or not all(isinstance(f, str) for f in files):
        raise AdaptationError(
            f"{folder.root}/run.json does not name the processed log (input.files); rerun "
            "`semfuse process` on the log."
        )
    if not isinstance(topic, str):
        raise AdaptationError(
            f"{folder.root} was processed without a LiDAR topic; semfuse adapt trains the "
            "LiDAR network and needs runs of logs with LiDAR scans."
        )
    config = load_process_config(folder.file("config.yaml"))
    clouds = _cloud_files(folder.cloud_files())
    if not clouds:
        raise AdaptationError(
            f"{folder.root} has no clouds (clouds/scan_*.ply); rerun `semfuse process` "
            "with clouds on (no --no-clouds, output.clouds: true)."
        )
    fov = _get(report, "counts", "points_in_camera_fov")
    return AdaptRun(
        root=folder.root,
        log_files=tuple(Path(f) for f in files),
        lidar_topic=topic,
        lidar_offset_ns=int(config.sync.lidar.offset_ns),
        w_img=float(config.fusion.cloud.w_img),
        points_in_fov=int(fov) if isinstance(fov, int) else 0,
        clouds=tuple(clouds),
        adaptation=_recorded_statistics(report.get("lidar_adaptation")),
        warning=warning,
    )


def _recorded_statistics(section: Any) -> ChannelStatistics | None:
    """The statistics of ``run.json``'s ``lidar_adaptation``, or None when absent or not
    of the five channels."""
    if not isinstance(section, dict):
        return None
    channels, mean, std = section.get("channels"), section.get("mean"), section.get("std")
    n = len(LIDAR_CHANNELS)
    if channels != list(LIDAR_CHANNELS) or not isinstance(mean, list) or not isinstance(std, list):
        return None
    if len(mean) != n or len(std) != n:
        return None
    try:
        return ChannelStatistics(
            tuple(channels),
            np.asarray(mean, np.float64),
            np.asarray(std, np.float64),
            int(section.get("pixels", 0)),
        )
    except (TypeError, ValueError):
        return None


def _cloud_files(paths: list[Path]) -> list[CloudFile]:
    out = []
    for p in paths:
        m = _CLOUD_RE.match(p.name)
        if m is not None:
            out.append(CloudFile(p, int(m.group(1)), int(m.group(2))))
    return sorted(out, key=lambda c: c.index)


_RUN_FILE = FileWording(
    unreadable="cannot read {path}: {err}; rerun `semfuse process`.",
    not_mapping="{path} is not a JSON object; rerun `semfuse process`.",
)


def _read_json(path: Path) -> dict[str, Any]:
    return read_json_object(path, AdaptationError, _RUN_FILE)


def _get(data: Any, *keys: str) -> Any:
    for key in keys:
        if not isinstance(data, dict):
            return None
        data = data.get(key)
    return data


def iter_log_scans(run: AdaptRun) -> Iterator[LidarScan]:
    """The run's LiDAR scans from its log, in log order, stamps shifted by the run's LiDAR
    offset (the stamps its cloud names carry); messages that do not decode are skipped
    (the run skipped them too)."""
    from semfuse_cli.errors import SemfuseError

    missing = [f for f in run.log_files if not f.exists()]
    if missing:
        raise AdaptationError(
            f"{run.root}: its log {missing[0]} is gone; semfuse adapt re-reads the scans "
            "from the processed log, so put the log back where run.json says it was."
        )
    files = list(run.log_files)
    with open_log(files[0] if len(files) == 1 else files, mcap_library=True) as log:
        for msg in log.messages([run.lidar_topic]):
            try:
                frame = decode_message(msg)
            except SemfuseError:
                continue
            if isinstance(frame, LidarScan):
                if run.lidar_offset_ns:
                    frame = _shifted(frame, run.lidar_offset_ns)
                yield frame


def _shifted(scan: LidarScan, offset_ns: int) -> LidarScan:
    import dataclasses

    return dataclasses.replace(scan, stamp_ns=scan.stamp_ns + offset_ns)


def first_scan(run: AdaptRun) -> LidarScan:
    """The run's first LiDAR scan with a valid return (for its geometry).

    Raises:
        AdaptationError: the log holds no such scan.
    """
    for scan in iter_log_scans(run):
        if scan.num_valid:
            return scan
    raise AdaptationError(
        f"{run.root}: its log {run.log_name} has no decodable LiDAR scan on "
        f"{run.lidar_topic}; semfuse adapt re-reads the scans from the log."
    )


def paired_scans(run: AdaptRun) -> Iterator[tuple[CloudFile, LidarScan]]:
    """Each cloud of the run with its scan from the log, in log order.

    Raises:
        AdaptationError: a cloud whose stamp no scan of the log has (the log is not the
            one the run processed).
    """
    waiting: dict[int, list[CloudFile]] = {}
    for cloud in run.clouds:
        waiting.setdefault(cloud.stamp_ns, []).append(cloud)
    for scan in iter_log_scans(run):
        queue = waiting.get(max(scan.stamp_ns, 0))
        if not queue:
            continue
        yield queue.pop(0), scan
        if not queue:
            del waiting[max(scan.stamp_ns, 0)]
    if waiting:
        left = sorted(c.path.name for cs in waiting.values() for c in cs)
        raise AdaptationError(
            f"{run.root}: {len(left)} cloud(s) (first {left[0]}) have no scan with their stamp "
            f"in {run.log_name}; is it the log the run processed? Rerun `semfuse process` "
            "on the log."
        )


def read_cloud(path: Path) -> CloudRecord:
    """The properties ``adapt`` needs of one run cloud.

    Raises:
        AdaptationError: the cloud lacks ``label``, ``in_fov``, ``entropy`` or ``range``.
    """
    cloud = read_labeled_cloud(path)
    extra = cloud.extra
    missing = [
        name
        for name, have in (
            ("label", cloud.labels is not None),
            ("in_fov", cloud.in_fov is not None),
            ("entropy", "entropy" in extra),
            ("range", "range" in extra),
        )
        if not have
    ]
    if missing:
        raise AdaptationError(
            f"{path} has no {', '.join(missing)} propert{'y' if len(missing) == 1 else 'ies'}; "
            "semfuse adapt reads clouds written by `semfuse process`."
        )
    assert cloud.labels is not None and cloud.in_fov is not None
    frame = next((c.split(" ", 1)[1] for c in cloud.comments if c.startswith("frame_id ")), None)
    return CloudRecord(
        xyz=cloud.xyz,
        labels=cloud.labels,
        label_lidar=_u8(extra.get("label_lidar")),
        label_image=_u8(extra.get("label_image")),
        entropy=np.asarray(extra["entropy"], np.float32),
        in_fov=cloud.in_fov,
        range_m=np.asarray(extra["range"], np.float32),
        scores=cloud.scores,
        frame_id=frame,
    )


def _u8(values: Array | None) -> U8 | None:
    return None if values is None else np.asarray(values, np.uint8)


def check_pairing(record: CloudRecord, scan: LidarScan, cloud: CloudFile) -> Index:
    """The scan point of every cloud point (``(N,)`` indices into the scan), after checking
    that the cloud holds the scan's valid returns in scan order.

    Raises:
        AdaptationError: the point counts or the ranges differ.
    """
    valid = np.flatnonzero(scan.valid)
    if valid.size != record.num_points:
        raise AdaptationError(
            f"{cloud.path}: the cloud has {record.num_points} points, its scan (stamp "
            f"{cloud.stamp_ns}) {valid.size} valid returns; the cloud does not hold that "
            "scan's valid returns, so its points cannot be mapped to range-image pixels. "
            "Rerun `semfuse process` on the log."
        )
    ranges = point_ranges(scan.xyz[valid]).astype(np.float32)
    diff = float(np.max(np.abs(ranges - record.range_m))) if valid.size else 0.0
    if not diff <= _RANGE_TOLERANCE_M:
        raise AdaptationError(
            f"{cloud.path}: the cloud's ranges differ from its scan's (stamp "
            f"{cloud.stamp_ns}) by up to {diff:.3g} m; the cloud does not hold that scan's "
            "points in scan order. Rerun `semfuse process` on the log."
        )
    return valid
