"""Logs as other people's drivers record them (issue 17's cases), written by the tests.

Each writer reproduces one case: a ros1-profile MCAP of an Ouster OS1-64 with its img_node
LiDAR images and no camera, a ROS 1 bag from a truck (a Luminar LiDAR, odometry without a
child frame, header stamps months away from the log time), KITTI-like frames whose
calibration changes mid-log, a static rig with a single odometry pose, driver per-point time
layouts, rosbag2 Foxy folders and Git LFS pointers. The LiDAR sees an analytic street (a
ground plane, two house fronts, a box), so every model has something to label.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from mcap.writer import Writer as McapWriter
from numpy.typing import NDArray
from rosbags.convert.converter import migrate_message
from rosbags.rosbag1 import Writer as Bag1Writer
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

from semfuse_cli.frames import PoseStamped, Transform
from semfuse_cli.geometry import invert_transform
from semfuse_cli.logs import encode
from semfuse_cli.logs._typestores import ros1_store, ros2_store
from semfuse_cli.sim.lidar import OUSTER_OFFSETS

T_LOG = 1_700_000_000_000_000_000  # the recording's clock
OUSTER_POINT_STEP = 48


def street_ranges(directions: NDArray[np.float64], height_m: float = 1.8) -> NDArray[np.float64]:
    """Range along each unit ray ``(N, 3)`` from a sensor ``height_m`` above a flat street
    between two house fronts (y = +-9 m, 12 m high) with a box (a parked car, 1.5 m high,
    1..3 m to the left, its front 6 m ahead); NaN where a ray hits nothing within 120 m."""
    return street_ranges_at(directions, height_m=height_m, box_x=6.0)


def beam_directions(elevations_deg: NDArray[np.float64], columns: int) -> NDArray[np.float64]:
    """``(H * W, 3)`` unit rays of a spinning LiDAR, rows top to bottom, columns from +x
    turning clockwise as Ouster's (azimuth ``2 pi (1 - c / W)``)."""
    el = np.radians(np.asarray(elevations_deg, dtype=np.float64))[:, None]
    az = 2 * np.pi * (1.0 - np.arange(columns) / columns)[None, :]
    return np.stack(
        [np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el) + 0 * az], axis=-1
    ).reshape(-1, 3)


def ouster_fields(rows: int, columns: int, sweep_ns: int = 100_000_000) -> dict[str, NDArray[Any]]:
    """The ouster-ros ``ouster_ros::Point`` fields of one scan of the street."""
    elevations = np.linspace(16.6, -16.6, rows)
    rays = beam_directions(elevations, columns)
    rng = street_ranges(rays)
    valid = np.isfinite(rng)
    xyz = np.where(valid[:, None], rays * np.nan_to_num(rng)[:, None], 0.0).astype(np.float32)
    col = np.tile(np.arange(columns), rows)
    return {
        "x": xyz[:, 0],
        "y": xyz[:, 1],
        "z": xyz[:, 2],
        "intensity": np.where(valid, 100.0, 0.0).astype(np.float32),
        "t": (col * sweep_ns // columns).astype(np.uint32),
        "reflectivity": np.where(valid, 40, 0).astype(np.uint16),
        "ring": np.repeat(np.arange(rows), columns).astype(np.uint16),
        "ambient": np.full(rows * columns, 7, np.uint16),
        "range": (np.nan_to_num(rng) * 1000).astype(np.uint32),
    }


class Ros1Mcap:
    """A ros1-profile MCAP (ROS 1 messages, ``ros1msg`` schemas), as the mcap CLI's
    ``convert`` or foxglove's recorder write a ROS 1 system's topics."""

    def __init__(self, path: Path) -> None:
        self._file = path.open("wb")
        self._writer = McapWriter(self._file)
        self._writer.start(profile="ros1", library="a driver of someone else")
        self._channels: dict[str, int] = {}
        self._cache: dict[str, object] = {}

    def write(self, topic: str, msgtype: str, log_time_ns: int, msg: Any) -> None:
        """A ROS 2 Humble message object, migrated to its ROS 1 definition."""
        ros1 = migrate_message(ros2_store(), ros1_store(), msgtype, msgtype, self._cache, msg)
        data = bytes(ros1_store().serialize_ros1(ros1, msgtype))
        text, _ = ros1_store().generate_msgdef(msgtype)
        self.write_raw(topic, msgtype.replace("/msg/", "/"), text, log_time_ns, data)

    def write_raw(
        self, topic: str, ros1_type: str, definition: str, log_time_ns: int, data: bytes
    ) -> None:
        """A message of a type semfuse does not know (a driver's own), already serialized."""
        channel = self._channels.get(topic)
        if channel is None:
            schema = self._writer.register_schema(ros1_type, "ros1msg", definition.encode())
            channel = self._writer.register_channel(topic, "ros1", schema)
            self._channels[topic] = channel
        self._writer.add_message(channel, log_time_ns, data, log_time_ns)

    def close(self) -> None:
        self._writer.finish()  # type: ignore[no-untyped-call]
        self._file.close()


def write_ouster_img_node_mcap(path: Path, scans: int = 3) -> Path:
    """An Ouster OS1-64 (512 x 10 mode) recorded by the ROS 1 driver into a ros1 MCAP: the
    organized cloud, the img_node's mono8 LiDAR images (range, intensity, noise), IMU and
    raw packets, the driver's static TF; no camera, no CameraInfo, no odometry."""
    rows, columns = 64, 512
    fields = ouster_fields(rows, columns)
    image = (np.arange(rows * columns) % 251).astype(np.uint8).reshape(rows, columns)
    imu = ros2_store().types["sensor_msgs/msg/Imu"]
    writer = Ros1Mcap(path)
    lidar = np.eye(4)
    lidar[:3, :3] = [[-1, 0, 0], [0, -1, 0], [0, 0, 1]]  # os_lidar: 180 deg about z
    lidar[2, 3] = 0.036
    writer.write(
        "/tf_static",
        "tf2_msgs/msg/TFMessage",
        T_LOG,
        encode.tf_message([Transform(T_LOG, "os_sensor", "os_lidar", lidar, True)]),
    )
    for i in range(scans):
        t = T_LOG + i * 100_000_000
        for k in range(10):
            ti = t + k * 10_000_000
            writer.write(
                "/os_cloud_node/imu",
                "sensor_msgs/msg/Imu",
                ti,
                imu(
                    header=encode.header(ti, "os_imu"),
                    orientation=ros2_store().types["geometry_msgs/msg/Quaternion"](
                        x=0.0, y=0.0, z=0.0, w=1.0
                    ),
                    orientation_covariance=np.zeros(9),
                    angular_velocity=ros2_store().types["geometry_msgs/msg/Vector3"](
                        x=0.0, y=0.0, z=0.0
                    ),
                    angular_velocity_covariance=np.zeros(9),
                    linear_acceleration=ros2_store().types["geometry_msgs/msg/Vector3"](
                        x=0.0, y=0.0, z=9.81
                    ),
                    linear_acceleration_covariance=np.zeros(9),
                ),
            )
            writer.write_raw(
                "/os_node/lidar_packets",
                "ouster_ros/PacketMsg",
                "uint8[] buf\n",
                ti,
                (12608).to_bytes(4, "little") + bytes(12608),
            )
        cloud = encode.pointcloud2(
            t, "os_lidar", fields, rows, columns, offsets=OUSTER_OFFSETS, point_step=48
        )
        writer.write("/os_cloud_node/points", "sensor_msgs/msg/PointCloud2", t, cloud)
        for name in ("range_image", "intensity_image", "noise_image"):
            writer.write(
                f"/img_node/{name}",
                "sensor_msgs/msg/Image",
                t,
                encode.image(t, "os_lidar", image, "mono8"),
            )
    writer.close()
    return path


def point_counts(fields: Mapping[str, NDArray[Any]]) -> int:
    """Valid returns of a field set (non-zero xyz)."""
    xyz = np.stack([fields["x"], fields["y"], fields["z"]], axis=1)
    return int(np.count_nonzero(np.any(xyz != 0, axis=1)))


DAY_NS = 86_400 * 1_000_000_000


def _ros1_store_with_tf() -> Any:
    """ROS 1 Noetic definitions, tf2_msgs, and ROS 1's own ``tf/tfMessage``."""
    store = get_typestore(Stores.ROS1_NOETIC)
    store.register(
        {n: f for n, f in ros2_store().fielddefs.items() if n.startswith("tf2_msgs/msg/")}
    )
    store.register(
        get_types_from_msg("geometry_msgs/TransformStamped[] transforms", "tf/msg/tfMessage")
    )
    return store


def forward_sweep(
    stamp_ns: int, truck_x: float, speed_mps: float, *, lines: int = 48, columns: int = 600
) -> tuple[dict[str, NDArray[Any]], NDArray[np.int64]]:
    """One sweep of a forward LiDAR (120 x 25 deg, lines swept top to bottom over 100 ms)
    2 m above a platform at ``truck_x`` driving at ``speed_mps`` along x (1.5 m behind
    the LiDAR): the x, y, z, intensity fields and each point's absolute time (ns)."""
    el = np.repeat(np.linspace(5.0, -20.0, lines), columns)
    az = np.tile(np.linspace(60.0, -60.0, columns), lines)
    rays = np.stack(
        [
            np.cos(np.radians(el)) * np.cos(np.radians(az)),
            np.cos(np.radians(el)) * np.sin(np.radians(az)),
            np.sin(np.radians(el)),
        ],
        axis=1,
    )
    dt = (np.repeat(np.arange(lines), columns) * (100_000_000 // lines)).astype(np.int64)
    # Each point sees the street from where the platform is at its own time; the parked
    # box stands at x = 30 m in the world.
    lidar_x = truck_x + 1.5 + speed_mps * dt * 1e-9
    rng = street_ranges_at(rays, height_m=2.0, box_x=30.0 - lidar_x)
    valid = np.isfinite(rng)
    xyz = np.where(valid[:, None], rays * np.nan_to_num(rng)[:, None], 0.0).astype(np.float32)
    fields = {
        "x": xyz[:, 0],
        "y": xyz[:, 1],
        "z": xyz[:, 2],
        "intensity": np.where(valid, 30.0, 0.0).astype(np.float32),
    }
    return fields, stamp_ns + dt


def driver_times(
    driver: str, times_ns: NDArray[np.int64], stamp_ns: int, *, absolute: bool
) -> dict[str, NDArray[Any]]:
    """Per-point time fields as ``driver`` defines them (docs/logs.md), absolute (on the
    stamp's clock) or relative to the scan stamp."""
    t = times_ns if absolute else times_ns - stamp_ns
    if driver == "ouster":
        return {"t": t.astype(np.uint32)}
    if driver == "velodyne":
        return {"time": (t * 1e-9).astype(np.float32)}
    if driver in ("hesai", "robosense"):
        return {"timestamp": t.astype(np.float64) * 1e-9}
    if driver == "livox":
        return {"offset_time": t.astype(np.uint32)}
    assert driver == "luminar"
    return {
        "time_sec": (t // 1_000_000_000).astype(np.uint32),
        "time_nsec": (t % 1_000_000_000).astype(np.uint32),
    }


def luminar_fields(stamp_ns: int, truck_x: float, speed_mps: float) -> dict[str, NDArray[Any]]:
    """A Luminar-like sweep with absolute ``time_sec``/``time_nsec`` (uint32)."""
    fields, times = forward_sweep(stamp_ns, truck_x, speed_mps)
    return {**fields, **driver_times("luminar", times, stamp_ns, absolute=True)}


Message = tuple[str, str, int, Any]  # topic, type, log time, ROS 2 message object


def moving_lidar_messages(
    driver: str, *, absolute: bool, scans: int = 3, speed_mps: float = 10.0
) -> list[Message]:
    """A platform driving at ``speed_mps`` past a parked box (x = 30 m) with a forward
    LiDAR whose per-point times follow ``driver``'s layout; odometry at 100 Hz, in log
    time order."""
    mount = np.eye(4)
    mount[:3, 3] = (1.5, 0.0, 2.0)
    out: list[Message] = [
        (
            "/tf_static",
            "tf2_msgs/msg/TFMessage",
            T_LOG - 50_000_000,
            encode.tf_message([Transform(T_LOG, "base_link", "lidar", mount, True)]),
        )
    ]
    for k in range(scans * 10 + 11):
        t = T_LOG + k * 10_000_000 - 50_000_000
        pose = np.eye(4)
        pose[0, 3] = speed_mps * (k * 0.01 - 0.05)
        odom = encode.odometry(PoseStamped(t, "odom", "base_link", pose))
        out.append(("/odom", "nav_msgs/msg/Odometry", t, odom))
    for i in range(scans):
        t = T_LOG + i * 100_000_000
        fields, times = forward_sweep(t, speed_mps * i * 0.1, speed_mps)
        fields = {**fields, **driver_times(driver, times, t, absolute=absolute)}
        cloud = encode.pointcloud2(t, "lidar", fields, 1, fields["x"].shape[0])
        out.append(("/points", "sensor_msgs/msg/PointCloud2", t + 100_000_000, cloud))
    return sorted(out, key=lambda m: m[2])


def write_moving_lidar_log(path: Path, driver: str, *, absolute: bool) -> Path:
    """:func:`moving_lidar_messages` as an MCAP file."""
    from semfuse_cli.logs import open_writer

    with open_writer(path, "mcap") as out:
        for topic, msgtype, t, msg in moving_lidar_messages(driver, absolute=absolute):
            out.write(topic, msgtype, t, msg, latched=topic == "/tf_static")
    return path


def write_foxy_bag(
    folder: Path, messages: list[Message], declared: Mapping[str, int] | None = None
) -> Path:
    """A rosbag2 folder as ROS 2 Foxy records it: ``metadata.yaml`` version 4 and one
    sqlite3 file (no ``schema`` table; ``topics`` with ``offered_qos_profiles``), written
    by hand (rosbags writes versions 8 and 9 only). ``declared``: message counts
    metadata.yaml states instead of the true ones (a stale or hand-edited file)."""
    import sqlite3

    folder.mkdir(parents=True)
    db = folder / f"{folder.name}_0.db3"
    topics: dict[str, tuple[int, str]] = {}
    counts: dict[str, int] = {}
    con = sqlite3.connect(db)
    con.executescript(
        """
        CREATE TABLE topics(id INTEGER PRIMARY KEY, name TEXT NOT NULL, type TEXT NOT NULL,
            serialization_format TEXT NOT NULL, offered_qos_profiles TEXT NOT NULL);
        CREATE TABLE messages(id INTEGER PRIMARY KEY, topic_id INTEGER NOT NULL,
            timestamp INTEGER NOT NULL, data BLOB NOT NULL);
        CREATE INDEX timestamp_idx ON messages (timestamp ASC);
        """
    )
    for topic, msgtype, t, msg in messages:
        if topic not in topics:
            topics[topic] = (len(topics) + 1, msgtype)
            con.execute(
                "INSERT INTO topics VALUES (?, ?, ?, 'cdr', '')", (topics[topic][0], topic, msgtype)
            )
        data = bytes(ros2_store().serialize_cdr(msg, msgtype))
        con.execute(
            "INSERT INTO messages (topic_id, timestamp, data) VALUES (?, ?, ?)",
            (topics[topic][0], t, data),
        )
        counts[topic] = counts.get(topic, 0) + 1
    con.commit()
    con.close()
    stated = {**counts, **(declared or {})}
    start = min(m[2] for m in messages)
    entries = "".join(
        f"""    - topic_metadata:
        name: {topic}
        type: {msgtype}
        serialization_format: cdr
        offered_qos_profiles: ""
      message_count: {stated[topic]}
"""
        for topic, (_, msgtype) in topics.items()
    )
    (folder / "metadata.yaml").write_text(
        f"""rosbag2_bagfile_information:
  version: 4
  storage_identifier: sqlite3
  relative_file_paths:
    - {db.name}
  duration:
    nanoseconds: {max(m[2] for m in messages) - start}
  starting_time:
    nanoseconds_since_epoch: {start}
  message_count: {sum(stated.values())}
  topics_with_message_count:
{entries}  compression_format: ""
  compression_mode: ""
""",
        encoding="utf-8",
    )
    return folder


LFS_POINTER = (
    "version https://git-lfs.github.com/spec/v1\n"
    "oid sha256:4d7a214614ab2935c943f9e0ff69d22eadbb8f32b1258daaa5e2ca24d17e2393\n"
    "size 5251290\n"
)


def street_ranges_at(
    directions: NDArray[np.float64], *, height_m: float, box_x: NDArray[np.float64] | float
) -> NDArray[np.float64]:
    """:func:`street_ranges` with the box's front face at ``box_x`` metres ahead (per ray)."""
    d = np.asarray(directions, dtype=np.float64)
    bx = np.broadcast_to(np.asarray(box_x, dtype=np.float64), d.shape[:1])
    with np.errstate(divide="ignore", invalid="ignore"):
        ground = np.where(d[:, 2] < -1e-6, -height_m / d[:, 2], np.inf)
        walls = np.where(np.abs(d[:, 1]) > 1e-6, 9.0 / np.abs(d[:, 1]), np.inf)
        walls = np.where(d[:, 2] * walls + height_m < 12.0, walls, np.inf)
        out = np.minimum(ground, walls)
        front = np.where(d[:, 0] > 1e-6, bx / d[:, 0], np.inf)
        y, z = d[:, 1] * front, d[:, 2] * front + height_m
        hit = (y > 1) & (y < 3) & (z > 0) & (z < 1.5) & (front < out)
        out = np.where(hit, front, out)
    return np.where(out < 120.0, out, np.nan)


TRUCK_CLOCK_NS = -120 * DAY_NS  # header stamps 120 days before the log times
TRUCK_SPEED = 10.0


def write_truck_bag(path: Path, scans: int = 4) -> Path:
    """A ROS 1 bag from a truck: a Luminar LiDAR (frame ``luminar_lidar``, per-point
    ``time_sec``/``time_nsec``), ``/gps/odom`` whose ``child_frame_id`` is empty, the mount
    on ``/tf`` as ROS 1 ``tf/tfMessage``, and header stamps 120 days before the log times
    (a clock that was never set)."""
    store = _ros1_store_with_tf()
    ros2 = ros2_store()
    cache: dict[str, object] = {}

    def ros1(msgtype: str, msg: Any) -> bytes:
        migrated = migrate_message(ros2, store, msgtype, msgtype, cache, msg)
        return bytes(store.serialize_ros1(migrated, msgtype))

    mount = np.eye(4)
    mount[:3, 3] = (1.5, 0.0, 2.0)
    with Bag1Writer(path) as bag:
        points = bag.add_connection(
            "/luminar/points", "sensor_msgs/msg/PointCloud2", typestore=store
        )
        odom = bag.add_connection("/gps/odom", "nav_msgs/msg/Odometry", typestore=store)
        tf = bag.add_connection("/tf", "tf/msg/tfMessage", typestore=store)
        for k in range(scans * 10 + 11):  # odometry and /tf at 100 Hz, from 50 ms before
            log_t = T_LOG + k * 10_000_000 - 50_000_000
            t = log_t + TRUCK_CLOCK_NS
            pose = np.eye(4)
            pose[0, 3] = TRUCK_SPEED * (k * 0.01 - 0.05)
            # The GPS driver leaves child_frame_id empty.
            odometry = encode.odometry(PoseStamped(t, "odom", "", pose))
            bag.write(odom, log_t, ros1("nav_msgs/msg/Odometry", odometry))
            edge = encode.tf_message([Transform(t, "base_link", "luminar_lidar", mount, False)])
            # tf/tfMessage and tf2_msgs/TFMessage are the same bytes on the wire.
            bag.write(tf, log_t, ros1("tf2_msgs/msg/TFMessage", edge))
        for i in range(scans):
            log_t = T_LOG + i * 100_000_000
            t = log_t + TRUCK_CLOCK_NS
            fields = luminar_fields(t, TRUCK_SPEED * i * 0.1, TRUCK_SPEED)
            count = fields["x"].shape[0]
            cloud = encode.pointcloud2(t, "luminar_lidar", fields, 1, count)
            # Logged when the sweep is complete, as a driver publishes it.
            bag.write(points, log_t + 100_000_000, ros1("sensor_msgs/msg/PointCloud2", cloud))
    return path


# KITTI's odometry calibration of sequence 00 (calib.txt), rounded: P2, R0_rect, Tr.
KITTI_P2 = np.array(
    [[718.856, 0.0, 607.1928, 45.38225], [0.0, 718.856, 185.2157, -0.1130887], [0, 0, 1, 0.0]]
)
KITTI_R0 = np.array(
    [
        [0.9999239, 0.00983776, -0.007445048],
        [-0.009869795, 0.9999421, -0.004278459],
        [0.007402527, 0.004351614, 0.9999631],
    ]
)
KITTI_TR = np.array(
    [
        [0.000427680, -0.9999672, -0.008084491, -0.01198459],
        [-0.007210626, 0.008081198, -0.9999413, -0.05403984],
        [0.9999738, 0.000485948, -0.007206933, -0.2921968],
    ]
)
KITTI_SIZE = (1242, 375)


@dataclass(frozen=True)
class KittiFrame:
    """One frame's calibration: ``p2 (3, 4)`` and ``t_cam_velo (4, 4)`` = P2's baseline
    . R0_rect . Tr (the rectified left colour camera from the Velodyne)."""

    p2: NDArray[np.float64]
    t_cam_velo: NDArray[np.float64]

    @property
    def k(self) -> NDArray[np.float64]:
        return self.p2[:, :3]


def kitti_frame(
    p2: NDArray[np.float64], r0: NDArray[np.float64], tr: NDArray[np.float64]
) -> KittiFrame:
    t = np.eye(4)
    t[:3, :3] = r0 @ tr[:, :3]
    t[:3, 3] = r0 @ tr[:, 3]
    t[0, 3] += p2[0, 3] / p2[0, 0]  # camera 2 sits beside the reference camera
    return KittiFrame(p2, t)


def kitti_calibrations() -> list[KittiFrame]:
    """Three frames whose calibration differs: the sequence's own; P2 with its principal
    point 40 px to the right; Tr turned 2 degrees about the camera's vertical axis."""
    moved = KITTI_P2.copy()
    moved[0, 2] += 40.0
    turn = np.radians(2.0)
    yaw = np.array([[np.cos(turn), 0, np.sin(turn)], [0, 1, 0], [-np.sin(turn), 0, np.cos(turn)]])
    turned = KITTI_TR.copy()
    turned[:, :3] = yaw @ KITTI_TR[:, :3]
    return [
        kitti_frame(KITTI_P2, KITTI_R0, KITTI_TR),
        kitti_frame(moved, KITTI_R0, KITTI_TR),
        kitti_frame(KITTI_P2, KITTI_R0, turned),
    ]


def hdl64_fields(columns: int = 1000) -> dict[str, NDArray[Any]]:
    """One HDL-64E sweep of the street (64 beams, +2 to -24.9 deg, 1.73 m above it),
    unorganized as kitti2bag writes it: x, y, z, intensity."""
    rays = beam_directions(np.linspace(2.0, -24.9, 64), columns)
    rng = street_ranges_at(rays, height_m=1.73, box_x=8.0)
    keep = np.isfinite(rng)
    xyz = (rays[keep] * rng[keep, None]).astype(np.float32)
    return {
        "x": xyz[:, 0],
        "y": xyz[:, 1],
        "z": xyz[:, 2],
        "intensity": np.full(xyz.shape[0], 0.3, np.float32),
    }


def write_kitti_calibration_log(
    path: Path,
    frames: list[KittiFrame] | None = None,
    single_pose: NDArray[np.float64] | None = None,
) -> list[KittiFrame]:
    """KITTI-like frames (HDL-64 geometry, a 1242 x 375 colour camera) whose calibration
    differs between frames (``frames``, default :func:`kitti_calibrations`): a CameraInfo
    (K and P from P2) and a re-published /tf_static (R0_rect . Tr) with every frame, as
    kitti2bag-style converters write them; a parked car's odometry (identity poses at
    10 Hz), or with ``single_pose`` one odometry message with that pose (a static rig)."""
    from semfuse_cli.frames import CameraInfo
    from semfuse_cli.logs import open_writer

    frames = frames if frames is not None else kitti_calibrations()
    w, h = KITTI_SIZE
    image = np.zeros((h, w, 3), np.uint8)
    image[: h // 2] = (120, 160, 220)  # sky
    image[h // 2 :] = (90, 90, 90)  # road
    fields = hdl64_fields()
    with open_writer(path, "mcap") as out:
        for i, frame in enumerate(frames):
            t = T_LOG + i * 100_000_000
            mount = np.eye(4)
            mount[2, 3] = 1.73
            edges = [
                Transform(t, "base_link", "velo_link", mount, True),
                Transform(
                    t, "velo_link", "camera_color_left", invert_transform(frame.t_cam_velo), True
                ),
            ]
            out.write(
                "/tf_static", "tf2_msgs/msg/TFMessage", t, encode.tf_message(edges), latched=True
            )
            for k in range(2):
                pose_t = t - 50_000_000 + k * 100_000_000
                if single_pose is not None and (i, k) != (0, 0):
                    continue
                pose = np.eye(4) if single_pose is None else single_pose
                out.write(
                    "/odom",
                    "nav_msgs/msg/Odometry",
                    pose_t,
                    encode.odometry(PoseStamped(pose_t, "map", "base_link", pose)),
                )
            info = CameraInfo(
                t, "camera_color_left", w, h, "plumb_bob", frame.k, np.zeros(5), np.eye(3), frame.p2
            )
            out.write(
                "/kitti/camera_color_left/camera_info",
                "sensor_msgs/msg/CameraInfo",
                t,
                encode.camera_info(info),
            )
            out.write(
                "/kitti/camera_color_left/image_raw",
                "sensor_msgs/msg/Image",
                t,
                encode.image(t, "camera_color_left", image, "rgb8"),
            )
            count = fields["x"].shape[0]
            out.write(
                "/kitti/velo/pointcloud",
                "sensor_msgs/msg/PointCloud2",
                t,
                encode.pointcloud2(t, "velo_link", fields, 1, count),
            )
    return frames
