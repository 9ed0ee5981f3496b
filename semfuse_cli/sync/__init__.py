"""Sensor synchronization (paper Sec. III-C): match multi-rate frames, with diagnostics.

Works on streams: pass 2 of the pipeline pushes time-ordered ``(kind, frame)`` pairs and
gets matched records back, with memory bounded by a time window. Frames that cannot be
projected correctly (no odometry, no ``CameraInfo``, a frame id missing from TF) become a
clear :class:`SyncError` or a counted skip, per ``sync.on_missing_*``.
"""

from semfuse_cli.sync.config import LidarStreamConfig, StreamConfig, SyncConfig
from semfuse_cli.sync.errors import SyncError, UnknownStreamError
from semfuse_cli.sync.records import (
    PairDiagnostics,
    SyncDiagnostics,
    SyncedImage,
    SyncedScan,
    SyncedView,
)
from semfuse_cli.sync.synchronizer import KINDS, ImageSynchronizer, ScanSynchronizer
from semfuse_cli.sync.validation import SensorFrame, SyncGeometry

__all__ = [
    "KINDS",
    "ImageSynchronizer",
    "LidarStreamConfig",
    "PairDiagnostics",
    "ScanSynchronizer",
    "SensorFrame",
    "StreamConfig",
    "SyncConfig",
    "SyncDiagnostics",
    "SyncError",
    "SyncGeometry",
    "SyncedImage",
    "SyncedScan",
    "SyncedView",
    "UnknownStreamError",
]
