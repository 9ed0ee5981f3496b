"""Cloud fusion: one LiDAR scan labeled from LiDAR, RGB and thermal (paper Eq. 2-3).

Per scan, the recipe is:

1. move the scan's points into each camera's frame at that camera's capture time, per
   point deskewed (Eq. 1 with per-point times; one deskew into the base frame, then one
   rigid transform per camera);
2. project them; keep those the camera sees (in the image, and not hidden behind nearer
   scan points or behind the aligned depth image);
3. inside the RGB camera's view, sample its class scores bilinearly and blend:
   ``c = (1 - w_img) c_LiDAR + w_img c_img`` (Eq. 2); elsewhere keep the LiDAR scores;
4. for every RGB and thermal box, take the points inside it, keep the box's depth
   foreground (:mod:`.foreground`), weight them with the box's Gaussian and blend the
   detected class in: ``c = (1 - w_det) c + w_det c_det`` (Eq. 3, boxes combined as in
   :mod:`.detections`);
5. label (argmax), colour, entropy, and the modalities that contributed.

:func:`fuse_point_sources` is steps 2-5 on points already in the camera frames;
:class:`CloudFuser` adds step 1 from the trajectory and the TF tree.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import cv2
import numpy as np

from semfuse_cli._arrays import F32, F64, I64, Bool, Floats, Index
from semfuse_cli.frames import Detections, LidarScan
from semfuse_cli.fusion.cloud_points import (
    PointView,
    ViewKind,
    fuse_point_sources,
    occlusion_tolerance_rel,
    occlusion_visible,
    spacing_of,
)
from semfuse_cli.fusion.config import CloudFusionConfig
from semfuse_cli.fusion.errors import FusionInputError
from semfuse_cli.fusion.records import CameraObservation, FusedCloud
from semfuse_cli.fusion.visibility import frustum_tangents, swept_frustum_candidates
from semfuse_cli.geometry import (
    CameraModel,
    MotionChain,
    TfTree,
    Trajectory,
    apply_per_point,
    invert_transform,
    unique_stamps,
)
from semfuse_cli.geometry.lidar_spacing import AngularSpacing, angular_spacing
from semfuse_cli.sync import SyncedScan
from semfuse_cli.taxonomy import Taxonomy

__all__ = [
    "CloudFuser",
    "PointView",
    "RigCamera",
    "fuse_point_sources",
    "occlusion_tolerance_rel",
    "occlusion_visible",
    "spacing_of",
]


@dataclass(frozen=True, slots=True)
class RigCamera:
    """One camera of the rig: its stream key (``rgb``, ``rgb@NAME``, ``thermal``, ...),
    kind (``rgb``: its detections are RGB_DET; ``thermal``: THERMAL_DET), name and model."""

    key: str
    kind: ViewKind
    name: str
    camera: CameraModel


# The deskew motion bound samples the sweep at this many instants and is widened by the
# factor (room for accelerations within a sweep; the samples are ~3 ms apart).
_MOTION_SAMPLES = 33
_SLACK_FACTOR = 1.5


def _cull_slack(
    radius: F32,
    mid_pose: F64,
    sample_poses: F64,
    *,
    used: I64 | None,
    mid: int,
    samples: I64,
) -> F32:
    """Per point, how far the cull may be off: float32 rounding (1e-4 r + 1 mm) and, when
    deskewing, the base motion rates over the sweep times the point's time from mid-sweep
    (exact for constant rates, widened 1.5x)."""
    slack = radius * np.float32(1e-4)
    slack += np.float32(1e-3)
    if used is None or not samples.size:
        return slack
    rel = invert_transform(mid_pose)[None] @ sample_poses
    dt = np.abs(samples - mid).astype(np.float64) * 1e-9
    cos = (np.trace(rel[:, :3, :3], axis1=1, axis2=2) - 1.0) / 2.0
    rotation = float(np.max(np.arccos(np.clip(cos, -1.0, 1.0)) / dt))
    translation = float(np.max(np.linalg.norm(rel[:, :3, 3], axis=1) / dt))
    motion = radius * np.float32(rotation)
    motion += np.float32(translation)
    motion *= np.abs((used - mid).astype(np.float32)) * np.float32(_SLACK_FACTOR * 1e-9)
    slack += motion
    return slack


class CloudFuser:
    """Fuses every scan of a flight (recipe steps 1-5) for one camera rig.

    Example::

        fuser = CloudFuser(config.cloud, taxonomy, trajectory, tf,
                           rgb_camera=CameraModel.from_camera_info(rgb_info),
                           thermal_camera=CameraModel.from_camera_info(thermal_info))
        for synced in scan_synchronizer.run(frames):
            cloud = fuser.fuse_synced(synced, lidar_model.predict(synced.scan),
                                      rgb_scores=..., rgb_detections=...,
                                      thermal_detections=...)
    """

    def __init__(
        self,
        config: CloudFusionConfig,
        taxonomy: Taxonomy,
        trajectory: Trajectory,
        tf: TfTree,
        *,
        rgb_camera: CameraModel | None = None,
        thermal_camera: CameraModel | None = None,
        rig: Sequence[RigCamera] = (),
    ) -> None:
        """Keep the rig: ``rgb_camera`` and ``thermal_camera`` (keys ``rgb``, ``thermal``)
        and the cameras of ``rig``; camera frames are the cameras' ``frame_id``.

        Raises:
            FrameLookupError: a camera frame is not connected to the odometry base frame.
        """
        self.config = config
        self.taxonomy = taxonomy
        self.trajectory = trajectory
        self.tf = tf
        self.base_frame = trajectory.child_frame_id
        pairs: tuple[tuple[ViewKind, CameraModel | None], ...] = (
            ("rgb", rgb_camera),
            ("thermal", thermal_camera),
        )
        given = [RigCamera(kind, kind, kind, cam) for kind, cam in pairs if cam is not None]
        self.rig: dict[str, RigCamera] = {c.key: c for c in (*given, *rig)}
        self.cameras: dict[str, CameraModel] = {k: c.camera for k, c in self.rig.items()}
        self._from_base: dict[str, MotionChain] = {}
        self._tangents: dict[str, tuple[float, float] | None] = {}
        for key, cam in self.cameras.items():
            self._from_base[key] = MotionChain(trajectory, tf, self.base_frame, cam.frame_id)
            self._tangents[key] = frustum_tangents(cam)
        self._to_base: dict[str, MotionChain] = {}
        # Each LiDAR's angular spacing, measured on its first scan (the occlusion test).
        self._spacings: dict[str, AngularSpacing | None] = {}
        # The cull cones of cameras given with observations (calibration changes).
        self._other_tangents: dict[int, tuple[CameraModel, tuple[float, float] | None]] = {}

    def with_config(self, config: CloudFusionConfig) -> CloudFuser:
        """The same rig with other settings (e.g. clustering off, for an ablation)."""
        return CloudFuser(
            config, self.taxonomy, self.trajectory, self.tf, rig=list(self.rig.values())
        )

    def _chain_to_base(self, frame_id: str) -> MotionChain:
        chain = self._to_base.get(frame_id)
        if chain is None:
            chain = MotionChain(self.trajectory, self.tf, frame_id, self.base_frame)
            self._to_base[frame_id] = chain
        return chain

    def _points_in_base(self, scan: LidarScan, index: Index) -> F64:
        chain = self._chain_to_base(scan.frame_id)
        return chain.points_in_camera(scan, scan.stamp_ns, deskew=self.config.deskew, index=index)

    def _views(
        self, scan: LidarScan, index: Index, observations: list[tuple[str, CameraObservation]]
    ) -> list[PointView]:
        """Step 1: each camera's view, with only the points it may see deskewed.

        A float32 cull of the raw points, moved with the base pose at mid-sweep, keeps a
        superset of the points in each camera's cone: each point gets a slack that bounds
        how far deskewing moves it (base motion rates times its time from mid-sweep, 1.5x).
        Only the union of the kept points is deskewed; on an OS0-128 most of the 131k points
        lie outside every camera's view. All poses come from two trajectory look-ups.
        """
        cfg = self.config
        t_l = scan.stamp_ns
        t_base_lidar = self._chain_to_base(scan.frame_id).t_base_lidar(t_l)
        everything = index.size == scan.xyz.shape[0]
        xyz = np.ascontiguousarray(scan.xyz if everything else scan.xyz[index], np.float32)
        x, y, z = cv2.split(xyz.reshape(-1, 1, 3))
        radius = np.asarray(cv2.magnitude(cv2.magnitude(x, y), z), dtype=np.float32).reshape(-1)
        radius += np.float32(np.linalg.norm(t_base_lidar[:3, 3]))
        used, mid, samples = self._sweep(scan, index, everything)
        cams = len(observations)
        stamps = [t_l, t_l + mid, *(obs.stamp_ns for _, obs in observations)]
        poses = self.trajectory.poses_at(np.concatenate([stamps, t_l + samples]))
        base_world = invert_transform(poses[0])
        slack = _cull_slack(
            radius, poses[1], poses[2 + cams :], used=used, mid=mid, samples=samples
        )
        # Raw points -> base at the scan stamp, as if measured at mid-sweep.
        t_ref_lidar = base_world @ poses[1] @ t_base_lidar
        culled: list[tuple[str, CameraObservation, F64, Index]] = []
        for i, (key, obs) in enumerate(observations):
            # Eq. 1 without the LiDAR mount: camera at t_c <- base at t_l.
            chain = self._from_base[key]
            t_cam_base = chain.t_cam_base(obs.stamp_ns) @ invert_transform(poses[2 + i]) @ poses[0]
            rows = swept_frustum_candidates(
                xyz,
                t_cam_base @ t_ref_lidar,
                self._tangents_of(key, obs),
                min_depth_m=cfg.min_depth_m,
                max_depth_m=cfg.max_depth_m,
                slack=slack,
            )
            culled.append((key, obs, t_cam_base, rows))
        wanted = np.zeros(index.size, dtype=bool)
        for *_, rows in culled:
            wanted[rows] = True
        in_base = self._deskewed(
            scan,
            index,
            xyz,
            wanted=wanted,
            used=used,
            base_world=base_world,
            t_base_lidar=t_base_lidar,
        )
        slot = np.cumsum(wanted) - 1  # row of each wanted point in `in_base`
        return [
            self._view(key, obs, in_base[slot[rows]], t_cb, rows) for key, obs, t_cb, rows in culled
        ]

    def _view(
        self,
        key: str,
        obs: CameraObservation,
        points: F64,
        t_cam_base: F64,
        rows: Index,
    ) -> PointView:
        cam = self.rig[key]
        tangents = self._tangents_of(key, obs)
        camera = self._camera_of(key, obs)
        return PointView(cam.kind, camera, points, obs, t_cam_base, tangents, rows, cam.name)

    def _sweep(
        self, scan: LidarScan, index: Index, everything: bool
    ) -> tuple[I64 | None, int, I64]:
        """The points' time offsets (None: not deskewed), the mid-sweep offset and the
        instants the motion bound samples (mid-sweep left out)."""
        offsets = scan.time_offset_ns
        if not (self.config.deskew and offsets is not None and index.size):
            return None, 0, np.zeros(0, dtype=np.int64)
        used = offsets if everything else offsets[index]
        lo, hi = int(used.min()), int(used.max())
        mid = (lo + hi) // 2
        samples = np.unique(np.rint(np.linspace(lo, hi, _MOTION_SAMPLES)).astype(np.int64))
        return used, mid, samples[samples != mid]

    def _deskewed(
        self,
        scan: LidarScan,
        index: Index,
        xyz: F32,
        *,
        wanted: Bool,
        used: I64 | None,
        base_world: F64,
        t_base_lidar: F64,
    ) -> F64:
        """The ``wanted`` points in the base frame at the scan stamp, each moved with the
        pose at its own time."""
        union = np.flatnonzero(wanted)
        if not union.size:
            return np.zeros((0, 3))
        if used is None:
            return self._points_in_base(scan, index[union])
        times, inverse = unique_stamps(scan.stamp_ns + used[union].astype(np.int64))
        per_time = base_world[None] @ self.trajectory.poses_at(times) @ t_base_lidar[None]
        return apply_per_point(per_time, inverse, xyz[union])

    def _camera_of(self, key: str, obs: CameraObservation) -> CameraModel:
        """The observation's camera model (its calibration at that stamp), else the rig's."""
        cam = obs.camera
        if cam is None:
            return self.cameras[key]
        if cam.frame_id != self.cameras[key].frame_id:
            raise FusionInputError(
                f"the {key} observation's camera is frame {cam.frame_id!r}, but this "
                f"CloudFuser's {key} camera is {self.cameras[key].frame_id!r}."
            )
        return cam

    def _tangents_of(self, key: str, obs: CameraObservation) -> tuple[float, float] | None:
        cam = obs.camera
        if cam is None:
            return self._tangents[key]
        cached = self._other_tangents.get(id(cam))
        if cached is None or cached[0] is not cam:
            cached = (cam, frustum_tangents(cam))
            self._other_tangents[id(cam)] = cached
        return cached[1]

    def _observed(
        self, observations: Mapping[str, CameraObservation | None]
    ) -> list[tuple[str, CameraObservation]]:
        given: list[tuple[str, CameraObservation]] = []
        for key, obs in observations.items():
            if obs is None:
                continue
            if key not in self.cameras:
                raise FusionInputError(
                    f"a {key} observation was given, but this CloudFuser has no {key} camera; "
                    f"pass {key}_camera=CameraModel.from_camera_info(...) when creating it."
                )
            given.append((key, obs))
        return given

    def fuse(
        self,
        scan: LidarScan,
        lidar_scores: Floats,
        rgb: CameraObservation | None = None,
        thermal: CameraObservation | None = None,
        more: Mapping[str, CameraObservation] | None = None,
    ) -> FusedCloud:
        """Fuse one scan with what the RGB and thermal cameras contributed (``more``: the
        rig's further cameras' observations by stream key).

        Raises:
            FusionInputError: an observation for a camera the rig does not have, or inputs
                of the wrong shape.
            ExtrapolationError, TrajectoryGapError: odometry does not cover the scan's
                points or a camera stamp.
        """
        observations = {"rgb": rgb, "thermal": thermal, **(more or {})}
        return self.fuse_sources(scan, lidar_scores, observations, image_only=False)[0]

    def fuse_sources(
        self,
        scan: LidarScan,
        lidar_scores: Floats,
        observations: Mapping[str, CameraObservation | None],
        *,
        image_only: bool = True,
    ) -> tuple[FusedCloud, FusedCloud | None]:
        """:meth:`fuse` with the cameras' ``observations`` by stream key (``rgb``,
        ``thermal``, the rig's further cameras; None: the camera said nothing), and with
        ``image_only`` also the cloud labeled from the cameras alone.

        The image-only cloud (the paper's "semantic cloud from image overlay", Table II) is
        the same projection with ``w_img = 1`` over uniform LiDAR scores: image scores and
        detections decide every point a camera sees; its ``modalities`` tell which points
        those are (no camera bit: the camera said nothing). The projection, deskewing and
        occlusion tests are computed once for both.
        """
        given = self._observed(observations)
        index = np.flatnonzero(scan.valid)
        # A scan without valid points has nothing to project (its cloud is empty).
        views = self._views(scan, index, given) if given and index.size else []

        return fuse_point_sources(
            lidar_scores,
            views,
            self.config,
            self.taxonomy,
            valid=scan.valid,
            stamp_ns=scan.stamp_ns,
            frame_id=scan.frame_id,
            image_only=image_only,
            spacing=self.spacing(scan) if views else None,
        )

    def spacing(self, scan: LidarScan) -> AngularSpacing | None:
        """The angular spacing of ``scan``'s LiDAR, measured once per frame id (None: too
        few returns; the default applies)."""
        if scan.frame_id not in self._spacings:
            found = None
            if self.config.lidar_spacing_deg is None:
                found = angular_spacing(scan.xyz[scan.valid])
            self._spacings[scan.frame_id] = found
        return self._spacings[scan.frame_id]

    def observations(
        self,
        synced: SyncedScan,
        *,
        rgb_scores: F32 | None = None,
        rgb_detections: Detections | None = None,
        thermal_detections: Detections | None = None,
        rgb_camera: CameraModel | None = None,
        thermal_camera: CameraModel | None = None,
    ) -> tuple[CameraObservation | None, CameraObservation | None]:
        """The RGB and thermal observations of a synced scan and the model outputs on it.

        The RGB (and its aligned depth) and thermal stamps come from the synced frames; a
        camera whose frame is missing contributes nothing. ``rgb_camera``,
        ``thermal_camera``: the models in effect at the frames' stamps, where a calibration
        changes during the log (None: the rig's).
        """
        rgb = thermal = None
        if synced.rgb is not None and "rgb" in self.cameras:
            depth = synced.depth.depth if synced.depth is not None else None
            rgb = CameraObservation(
                synced.rgb.stamp_ns, rgb_scores, rgb_detections, depth, rgb_camera
            )
        elif rgb_scores is not None or rgb_detections is not None:
            raise FusionInputError(
                "RGB scores or detections were given for a scan without an RGB frame (or a "
                "fuser without an RGB camera); they cannot be projected without its stamp."
            )
        if synced.thermal is not None and "thermal" in self.cameras:
            thermal = CameraObservation(
                synced.thermal.stamp_ns, detections=thermal_detections, camera=thermal_camera
            )
        elif thermal_detections is not None:
            raise FusionInputError(
                "thermal detections were given for a scan without a thermal frame (or a "
                "fuser without a thermal camera); they cannot be projected without its stamp."
            )
        return rgb, thermal

    def fuse_synced(
        self,
        synced: SyncedScan,
        lidar_scores: Floats,
        *,
        rgb_scores: F32 | None = None,
        rgb_detections: Detections | None = None,
        thermal_detections: Detections | None = None,
    ) -> FusedCloud:
        """:meth:`fuse` for a :class:`~semfuse_cli.sync.SyncedScan` and the model outputs
        (see :meth:`observations`)."""
        rgb, thermal = self.observations(
            synced,
            rgb_scores=rgb_scores,
            rgb_detections=rgb_detections,
            thermal_detections=thermal_detections,
        )
        return self.fuse(synced.scan, lidar_scores, rgb, thermal)
