"""The valid inputs the cases damage: small simulated flights, a finished run, model folders.

Each is made once per workspace, on first use, and cases copy what they change into their
own folder, so no case can spoil another's input.
"""

from __future__ import annotations

import shutil
from dataclasses import replace
from pathlib import Path
from typing import TYPE_CHECKING

from faults import mutate

if TYPE_CHECKING:
    from semfuse_cli.sim import SimConfig

#: The base flight: the sample flight's reduced sensors (OS-0-64, 512 columns, a 424x240
#: camera, a 320x256 thermal camera), 0.5 s: five scans, fifteen camera frames.
DURATION_S = 0.5
SEED = 3
#: Copies of the base flight in the long flight of the signal cases (1.5 s, 15 scans).
LONG_REPEAT = 3

LIDAR_TOPIC = "/ouster/points"
RGB_TOPIC = "/camera/color/image_raw/compressed"
RGB_INFO_TOPIC = "/camera/color/camera_info"
DEPTH_TOPIC = "/camera/aligned_depth_to_color/image_raw"
DEPTH_INFO_TOPIC = "/camera/aligned_depth_to_color/camera_info"
THERMAL_TOPIC = "/thermal/image_raw"
THERMAL_INFO_TOPIC = "/thermal/camera_info"
ODOM_TOPIC = "/odom"
TF_TOPIC = "/tf_static"

BUNDLED_MODELS = Path(__file__).resolve().parents[2] / "semfuse_cli" / "models" / "bundled" / "sim"


class Assets:
    """Lazily built inputs under ``root`` (one folder per workspace)."""

    def __init__(self, root: Path) -> None:
        self.root = root
        root.mkdir(parents=True, exist_ok=True)

    def flight(self, fmt: str = "mcap") -> Path:
        """The base flight as ``base.mcap``, ``base.bag`` or the ROS 2 folder ``base_ros2``,
        with its annotated map (``base.ply`` + ``base.yaml``) beside the MCAP."""
        name = {"mcap": "base.mcap", "bag": "base.bag", "ros2": "base_ros2"}[fmt]
        path = self.root / fmt / name
        if not path.exists():
            from semfuse_cli.sim import simulate

            path.parent.mkdir(parents=True, exist_ok=True)
            simulate(path, _sim_config(fmt))
        return path

    def ground_truth(self) -> Path:
        """The base flight's annotated map (PLY; its sidecar is the ``.yaml`` beside it)."""
        return self.flight("mcap").with_suffix(".ply")

    def bag(self, compression: str) -> Path:
        """The base flight as a ROS 1 bag with ``lz4``, ``bz2`` or ``none`` chunks."""
        if compression == "lz4":
            return self.flight("bag")
        path = self.root / f"bag_{compression}" / "base.bag"
        if not path.exists():
            path.parent.mkdir(parents=True, exist_ok=True)
            partial = path.with_name(".base.bag.partial")
            partial.unlink(missing_ok=True)
            _recompress_bag(self.flight("bag"), partial, compression)
            partial.rename(path)
        return path

    def long_flight(self) -> Path:
        """:data:`LONG_REPEAT` copies of the base flight one after another: a run that lasts
        long enough to be signalled at several moments."""
        path = self.root / "long" / "long.mcap"
        if not path.exists():
            path.parent.mkdir(parents=True, exist_ok=True)
            partial = path.with_name(".long.mcap.partial")
            mutate.rewrite_mcap(self.flight("mcap"), partial, repeat=LONG_REPEAT)
            partial.rename(path)
        return path

    def run(self) -> Path:
        """A finished ``semfuse process`` run of the base flight (clouds and map, no
        videos), its log beside it."""
        run = self.root / "run" / "run"
        if not (run / "run.json").is_file():
            from faults.runner import run_main

            log = copy_into(self.flight("mcap"), self.root / "run")
            code, _, err = run_main(["process", str(log), "-o", str(run), "--no-videos", "-q"])
            if code != 0:
                raise RuntimeError(f"the base run failed ({code}): {err[-2000:]}")
        return run

    def model(self, role: str, dest: Path) -> Path:
        """A copy of a bundled sim-set model folder (``model.onnx``, ``manifest.yaml``) in
        ``dest``; returns its manifest."""
        folder = dest / role
        shutil.copytree(BUNDLED_MODELS / role, folder)
        return folder / "manifest.yaml"


def copy_into(src: Path, folder: Path, name: str | None = None) -> Path:
    """Copy a file or a folder (a ROS 2 bag) into ``folder``; a log's annotated map and
    sidecar come with it."""
    folder.mkdir(parents=True, exist_ok=True)
    dst = folder / (name or src.name)
    if src.is_dir():
        shutil.copytree(src, dst, symlinks=True)
    else:
        shutil.copy2(src, dst)
    return dst


def _sim_config(fmt: str) -> SimConfig:
    from semfuse_cli.sim import preset_config
    from semfuse_cli.sim.config import uniform_beams

    base = preset_config(
        duration_s=DURATION_S, seed=SEED, columns=512, fmt=fmt, ground_truth_topics=False
    )
    lidar = replace(base.lidar, model="OS-0-64", beam_altitudes_deg=uniform_beams(45.0, -45.0, 64))
    camera = replace(
        base.camera, intrinsics=base.camera.intrinsics.scaled(424, 240), jpeg_quality=80
    )
    thermal = replace(base.thermal, intrinsics=base.thermal.intrinsics.scaled(320, 256))
    return replace(base, lidar=lidar, cameras=(camera,), thermal=thermal)


def _recompress_bag(src: Path, dst: Path, compression: str) -> None:
    from rosbags.rosbag1 import Reader, Writer

    writer = Writer(dst)
    if compression == "bz2":
        writer.set_compression(Writer.CompressionFormat.BZ2)
    elif compression != "none":
        raise ValueError(f"unknown bag compression {compression!r}")
    with Reader(src) as reader, writer:
        connections = {}
        for conn in reader.connections:
            connections[conn.id] = writer.add_connection(
                conn.topic,
                conn.msgtype,
                msgdef=conn.msgdef.data,
                md5sum=conn.digest,
                latching=getattr(conn.ext, "latching", None),
            )
        for conn, stamp, data in reader.messages():
            writer.write(connections[conn.id], stamp, data)
