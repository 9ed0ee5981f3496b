"""Synthetic flights with ground truth: ``semfuse simulate``'s library side.

A deterministic simulator of the paper's platform (DJI M210 with an Ouster OS0-128, a
RealSense D455 RGB-D camera and a FLIR ADK thermal camera, Bultmann et al. 2021,
Sec. III-A) flying over a procedural urban scene, or of a KITTI-like car with a Velodyne
HDL-64E; ``rig`` picks the cameras (``paper``: two stacked RGB-D cameras, ``surround``: six
cameras around a car; :mod:`~semfuse_cli.sim.rig_presets`). It writes a log through
:mod:`semfuse_cli.logs` with every sensor, odometry and ``/tf_static``, per-point /
per-pixel labels and 2-D boxes on ``/ground_truth/...`` topics, and the annotated voxel map
beside the log. See ``docs/simulator.md``.

Example::

    from semfuse_cli.sim import preset_config, simulate
    result = simulate(Path("flight.mcap"), preset_config(duration_s=3.0, seed=7))
    print(result.map_path, result.messages)
"""

from semfuse_cli.sim.config import (
    CameraConfig,
    Extrinsic,
    GroundTruthConfig,
    LidarConfig,
    OdometryConfig,
    PinholeConfig,
    PlatformConfig,
    SceneConfig,
    SimConfig,
    ThermalConfig,
    preset_config,
)
from semfuse_cli.sim.errors import SimConfigError, SimError
from semfuse_cli.sim.publish import GT as GROUND_TRUTH_TOPICS
from semfuse_cli.sim.simulate import SimResult, simulate

__all__ = [
    "GROUND_TRUTH_TOPICS",
    "CameraConfig",
    "Extrinsic",
    "GroundTruthConfig",
    "LidarConfig",
    "OdometryConfig",
    "PinholeConfig",
    "PlatformConfig",
    "SceneConfig",
    "SimConfig",
    "SimConfigError",
    "SimError",
    "SimResult",
    "ThermalConfig",
    "preset_config",
    "simulate",
]
