"""The stages of a run, built from the log's context and the config: the camera models,
the cloud fuser over every camera, the map, and per RGB camera its image fusers and image
stage (each ``make_*`` takes what it needs, nothing of the run's state)."""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

from semfuse_cli.export import FrameIndex, RunFolder
from semfuse_cli.frames import LidarScan
from semfuse_cli.fusion import CloudFuser, ImageRig
from semfuse_cli.fusion.cloud import RigCamera
from semfuse_cli.geometry.calibration import CameraModels
from semfuse_cli.mapping import SemanticVoxelMap
from semfuse_cli.models.lidar_input import ChannelStatisticsAccumulator
from semfuse_cli.pipeline.cameras import CameraTopics
from semfuse_cli.pipeline.config import ProcessConfig
from semfuse_cli.pipeline.context import LogContext, ScanSample
from semfuse_cli.pipeline.frame_gate import FrameGate
from semfuse_cli.pipeline.image_stage import ImageFusers, ImageStage
from semfuse_cli.pipeline.perception import Perception
from semfuse_cli.pipeline.resolution import FrameScaler, ResolutionConfig
from semfuse_cli.pipeline.stream import FrameStream
from semfuse_cli.pipeline.timing import StageTimer
from semfuse_cli.pipeline.topics import TopicSelection
from semfuse_cli.taxonomy import Taxonomy

#: Per RGB camera name: its image fusers (one per calibration) and its rig.
ImageFuserSets = dict[str, tuple[ImageFusers, ImageRig | None]]


@dataclass(slots=True, eq=False)
class Parts:
    """What a run builds from the log and the config before its folder exists."""

    selection: TopicSelection
    ctx: LogContext
    perception: Perception
    window: tuple[int | None, int | None]
    fuser: CloudFuser | None
    voxel_map: SemanticVoxelMap | None
    image_fusers: ImageFuserSets
    stream: FrameStream


def scaled_context(
    ctx: LogContext,
    selection: TopicSelection,
    resolution: ResolutionConfig,
    perception: Perception,
) -> tuple[LogContext, dict[str, FrameScaler], dict[str, int]]:
    """The context with every camera's calibrations scaled to the working resolution, the
    frame scalers by kind, and the JPEG reductions by camera stream key."""
    rgb_scale = FrameScaler(resolution.rgb_max_width)
    thermal_model = perception.thermal_det
    thermal_scale = FrameScaler(
        resolution.thermal_width(thermal_model.spec.width if thermal_model else None)
    )
    reductions = {}
    scaled = {}
    for cam in selection.cameras:
        timeline = ctx.cameras.get(cam.name)
        if timeline is None:
            continue
        scale = rgb_scale if cam.kind == "rgb" else thermal_scale
        if cam.kind == "rgb" and len(timeline.sizes) == 1:
            reductions[cam.key] = rgb_scale.jpeg_reduction(timeline.first)
        scaled[cam.name] = timeline.map(scale.info)
    ctx = dataclasses.replace(ctx, cameras=scaled)
    scalers = {"rgb": rgb_scale, "depth": rgb_scale, "thermal": thermal_scale}
    return ctx, scalers, reductions


def camera_models(
    selection: TopicSelection, ctx: LogContext, perception: Perception, rectified: bool
) -> dict[str, CameraModels]:
    """The camera models by stream key, one per calibration the log has: every RGB
    camera, and the thermal ones with a thermal detector."""
    out: dict[str, CameraModels] = {}
    for cam in selection.cameras:
        timeline = ctx.cameras.get(cam.name)
        if timeline is None or (cam.kind == "thermal" and perception.thermal_det is None):
            continue
        out[cam.key] = CameraModels(timeline, rectified)
    return out


def make_fusers(
    config: ProcessConfig,
    taxonomy: Taxonomy,
    selection: TopicSelection,
    ctx: LogContext,
    perception: Perception,
    *,
    models: Mapping[str, CameraModels],
    notes: list[str],
) -> tuple[CloudFuser | None, SemanticVoxelMap | None, ImageFuserSets]:
    """The cloud fuser over every camera and the map (with a LiDAR; a static rig's
    trajectory is constant), and per RGB camera its image fusers and rig (with a
    segmentation)."""
    cams = {c.key: c for c in selection.cameras if c.key in models}
    traj = ctx.trajectory
    fuser = None
    if traj is not None and selection.lidar is not None:
        sees = perception.rgb_seg is not None or perception.rgb_det is not None
        rig = [
            RigCamera(key, "rgb" if c.kind == "rgb" else "thermal", c.name, models[key].first)
            for key, c in cams.items()
            if c.kind == "thermal" or sees
        ]
        fuser = CloudFuser(config.fusion.cloud, taxonomy, traj, ctx.tf, rig=rig)
    elif selection.lidar is not None:
        notes.append("no frame to put the rig's base at: clouds stay in the LiDAR frame")
    voxel_map = None
    if config.output.map and fuser is not None:
        voxel_map = SemanticVoxelMap(taxonomy.num_classes, config.mapping)
    image_fusers: ImageFuserSets = {}
    thermal = models.get("thermal")
    for key, cam in cams.items():
        if cam.kind != "rgb" or perception.rgb_seg is None:
            continue
        fusers = ImageFusers(config.fusion.image, taxonomy, models[key], thermal)
        rig_of = None
        if traj is not None:
            thermal_frame = thermal.first.frame_id if thermal else None
            rig_of = ImageRig(traj, ctx.tf, models[key].first.frame_id, thermal_frame)
        image_fusers[cam.name] = (fusers, rig_of)
    if len(cams) > 1:  # each camera's model calls timed on their own (run.json)
        perception.camera_timers = {m.first.frame_id: StageTimer() for m in models.values()}
    return fuser, voxel_map, image_fusers


def make_image_stages(
    config: ProcessConfig,
    taxonomy: Taxonomy,
    perception: Perception,
    run: RunFolder,
    *,
    timer: StageTimer,
    rgb: Sequence[CameraTopics],
    image_fusers: ImageFuserSets,
) -> dict[str, ImageStage]:
    """One image stage per RGB camera (the first camera's with the thermal video),
    sharing one frame index; a camera without a segmentation still writes its detection
    video."""
    named = len(rgb) > 1
    index = FrameIndex()
    gate = FrameGate(config.models.image_rate_hz)
    stages: dict[str, ImageStage] = {}
    for i, cam in enumerate(rgb):
        fusers, rig = image_fusers.get(cam.name, (None, None))
        stages[cam.name] = ImageStage(
            config.output,
            taxonomy,
            perception,
            fuser=fusers.first if fusers is not None else None,
            rig=rig,
            run=run,
            timer=timer,
            retarget=fusers.at if fusers is not None and fusers.changes else None,
            camera=cam.name if named else "",
            frames=index,
            thermal_video=i == 0,
            gate=gate,
        )
    return stages


def adaptation_sample(
    perception: Perception,
    wanted: int,
    expected: int,
    timer: StageTimer,
    window: tuple[int | None, int | None],
) -> tuple[ScanSample | None, ChannelStatisticsAccumulator | None]:
    """The LiDAR scans pass 1 hands to the adaptation: ``wanted`` of the ``expected``
    scans spread evenly over the window (paper Sec. IV-B: statistics of the log itself)."""
    model = perception.lidar_raw
    if model is None or wanted == 0:
        return None, None
    acc = ChannelStatisticsAccumulator(model.spec.channels)

    def add(scan: LidarScan) -> None:
        with timer.stage("lidar_adaptation"):
            acc.add(model.range_image(scan))

    step = max(1, expected // wanted)
    return ScanSample(wanted, step, add, window[0], window[1]), acc
