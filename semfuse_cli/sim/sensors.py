"""One frame of each camera: cast, shadow test, then the sensor models.

These are the per-frame recipes :mod:`semfuse_cli.sim.simulate` calls; each returns a
frozen record so the orchestrator only schedules and writes.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from semfuse_cli._arrays import F32, F64, U8, U16, Bool
from semfuse_cli.frames import CameraInfo
from semfuse_cli.sim._linalg import dot3
from semfuse_cli.sim.boxes import Boxes, boxes_from_instances
from semfuse_cli.sim.camera import (
    CameraModel,
    View,
    camera_model,
    pixel_bounds,
    render_many,
    split_view,
)
from semfuse_cli.sim.classes import class_ids
from semfuse_cli.sim.config import CameraConfig, SimConfig
from semfuse_cli.sim.culling import AgentCull, cull_view, merge_culls
from semfuse_cli.sim.materials import MaterialTable, material_table
from semfuse_cli.sim.raycast import SceneCaster
from semfuse_cli.sim.rgb import render_depth, render_rgb, vignette
from semfuse_cli.sim.rig import Rig
from semfuse_cli.sim.rng import NoiseBank, stream
from semfuse_cli.sim.scene import Scene
from semfuse_cli.sim.shadows import ShadowMap, build_shadow_map
from semfuse_cli.sim.surfaces import Surfaces
from semfuse_cli.sim.thermal import fixed_pattern, render_thermal
from semfuse_cli.sim.trajectory import Trajectory

_SHADOW_BIAS_M = 0.03


@dataclass(slots=True)
class Timings:
    """Seconds spent per stage (mutable accumulator, reported in ``SimResult``)."""

    seconds: dict[str, float] = field(default_factory=dict)

    def add(self, stage: str, since: float) -> float:
        now = time.perf_counter()
        self.seconds[stage] = self.seconds.get(stage, 0.0) + now - since
        return now


@dataclass(frozen=True, slots=True, eq=False)
class ColorFrame:
    """RGB ``(H, W, 3) uint8``, depth ``(H, W) uint16`` mm (None if disabled), labels
    ``(H, W) uint8`` and boxes of one RGB-D frame of the camera named ``camera``."""

    stamp_ns: int
    rgb: U8
    depth_mm: U16 | None
    labels: U8
    boxes: Boxes
    info: CameraInfo
    camera: str = "camera"


@dataclass(frozen=True, slots=True, eq=False)
class ThermalFrame:
    """Raw counts ``(H, W) uint16``, labels ``(H, W) uint8`` and boxes of one frame."""

    stamp_ns: int
    counts: U16
    labels: U8
    boxes: Boxes
    info: CameraInfo


def sun_lit(view: View, caster: SceneCaster, shadow_map: ShadowMap, cull: AgentCull) -> Bool:
    """``(N,) bool``: the hit faces the sun and neither the static scene (shadow map) nor an
    agent (shadow rays, only near the agents' shadow volumes) blocks it."""
    hits = view.hits
    sun = shadow_map.sun
    cos = dot3(hits.normal, sun)
    lit = hits.hit & (cos > 0)
    idx = np.flatnonzero(lit)
    lit[idx] = shadow_map.lit(view.points[idx], cos[idx])
    idx = np.flatnonzero(cull.shadow_pixels & lit)
    if idx.size:
        rays = np.empty((idx.size, 6), np.float32)
        rays[:, :3] = view.points[idx] + hits.normal[idx] * np.float32(_SHADOW_BIAS_M)
        rays[:, 3:] = sun.astype(np.float32)
        lit[idx] = ~caster.agents_occlude(rays, view.t_s, cull.agents)
    return lit


@dataclass(frozen=True, slots=True, eq=False)
class _ColorCamera:
    """What is fixed about one RGB-D camera: its config, rays and noise banks."""

    config: CameraConfig
    model: CameraModel
    vignetting: F32
    rgb_noise: NoiseBank
    depth_noise: NoiseBank
    purpose: str  # of its per-frame random stream


def _color_camera(cfg: CameraConfig, seed: int) -> _ColorCamera:
    model = camera_model(cfg.intrinsics)
    n = model.rays.shape[0]
    # The default camera keeps its historical stream names: its frames stay bit-identical.
    prefix = "" if cfg.name == "camera" else f"{cfg.name}/"
    return _ColorCamera(
        cfg,
        model,
        vignette(model),
        NoiseBank(3 * n, seed, f"{prefix}camera_noise"),
        NoiseBank(n, seed, f"{prefix}depth_noise"),
        f"{prefix}camera",
    )


class CameraSim:
    """Everything fixed about the cameras (every RGB-D one and the thermal one), and their
    per-frame recipes."""

    def __init__(
        self,
        config: SimConfig,
        scene: Scene,
        caster: SceneCaster,
        rig: Rig,
        *,
        trajectory: Trajectory,
        timings: Timings,
    ) -> None:
        self.config = config
        self.scene = scene
        self.caster = caster
        self.rig = rig
        self.trajectory = trajectory
        self.timings = timings
        self.materials: MaterialTable = material_table()
        self.surfaces = Surfaces(caster, self.materials, scene.sun)
        self._colors = [_color_camera(cam, config.seed) for cam in config.cameras]
        self.thermal = camera_model(config.thermal.intrinsics)
        self._pattern = fixed_pattern(self.thermal, config.thermal, config.seed)
        self.shadow_map: ShadowMap | None = None
        if config.scene.shadows:
            t0 = time.perf_counter()
            self.shadow_map = build_shadow_map(scene.static, scene.sun, threads=config.threads)
            timings.add("shadow_map", t0)

    @property
    def color(self) -> CameraModel:
        """The first camera's model (the default rig's one camera)."""
        return self._colors[0].model

    def _views(
        self,
        models: list[CameraModel],
        t_base_cams: list[F64],
        stamp_ns: int,
        *,
        stage: str,
    ) -> list[tuple[View, Bool | None]]:
        """Cameras exposed at ``stamp_ns``: culled one by one, cast and shadow-tested
        together (one agents' scene for all, see :func:`render_many`)."""
        t0 = time.perf_counter()
        base = self.trajectory.poses(np.array([stamp_ns]))[0]
        poses = [base @ t for t in t_base_cams]
        t_s = (stamp_ns - self.trajectory.start_ns) * 1e-9
        sun = self.scene.sun if self.shadow_map is not None else None
        culls = [
            cull_view(m, pose, self.scene.actors, t_s, sun)
            for m, pose in zip(models, poses, strict=True)
        ]
        cull = culls[0] if len(culls) == 1 else merge_culls(culls)
        whole = render_many(
            models, self.caster, poses, t_s, near_agents=cull.pixels, agents=cull.agents
        )
        views = split_view(whole, models, poses)
        t0 = self.timings.add(f"{stage}_cast", t0)
        lits: list[Bool | None] = [None] * len(views)
        if self.shadow_map is not None:
            lit = sun_lit(whole, self.caster, self.shadow_map, cull)
            lits = list(np.split(lit, pixel_bounds(models)[1:-1]))
        self.timings.add(f"{stage}_shadows", t0)
        return list(zip(views, lits, strict=True))

    def _labels(
        self, view: View, model: CameraModel, stamp_ns: int, frame_id: str
    ) -> tuple[U8, Boxes]:
        tri = view.hits.triangle
        labels = self.caster.class_id[tri].reshape(model.shape)
        instance = self.caster.instance[tri].reshape(model.shape)
        boxes = boxes_from_instances(
            stamp_ns,
            frame_id,
            instance,
            self.scene.instance_class,
            boxed=class_ids().boxed,
            min_pixels=self.config.ground_truth.min_box_pixels,
        )
        return labels, boxes

    def color_frame(self, index: int, stamp_ns: int) -> ColorFrame:
        """The first camera's RGB-D frame ``index`` at ``stamp_ns``."""
        return self.color_frames((0,), index, stamp_ns)[0]

    def color_frames(self, cameras: tuple[int, ...], index: int, stamp_ns: int) -> list[ColorFrame]:
        """RGB-D frame ``index`` of each of ``cameras`` (indices into ``config.cameras``),
        all exposed at ``stamp_ns``."""
        cams = [self._colors[i] for i in cameras]
        views = self._views(
            [c.model for c in cams],
            [self.rig.t_base_cameras[i] for i in cameras],
            stamp_ns,
            stage="camera",
        )
        return [
            self._shade(cam, view, lit, index, stamp_ns)
            for cam, (view, lit) in zip(cams, views, strict=True)
        ]

    def _shade(
        self,
        cam: _ColorCamera,
        view: View,
        lit: Bool | None,
        index: int,
        stamp_ns: int,
    ) -> ColorFrame:
        cfg, model = cam.config, cam.model
        t0 = time.perf_counter()
        rng = stream(self.config.seed, cam.purpose, index)
        rgb = render_rgb(
            view,
            model,
            self.surfaces,
            lit=lit,
            config=cfg,
            vignetting=cam.vignetting,
            noise=cam.rgb_noise.take(rng),
        )
        depth = (
            render_depth(view, model, cfg, cam.depth_noise.take(rng), rng) if cfg.depth else None
        )
        t0 = self.timings.add("camera_shading", t0)
        labels, boxes = self._labels(view, model, stamp_ns, cfg.frame_id)
        self.timings.add("camera_ground_truth", t0)
        return ColorFrame(
            stamp_ns, rgb, depth, labels, boxes, model.camera_info(stamp_ns, cfg.frame_id), cfg.name
        )

    def thermal_frame(self, index: int, stamp_ns: int) -> ThermalFrame:
        """The thermal frame ``index`` at ``stamp_ns``."""
        cfg = self.config.thermal
        ((view, lit),) = self._views(
            [self.thermal], [self.rig.t_base_thermal], stamp_ns, stage="thermal"
        )
        t0 = time.perf_counter()
        counts = render_thermal(
            view,
            self.thermal,
            self.surfaces,
            lit=lit,
            config=cfg,
            pattern=self._pattern,
            rng=stream(self.config.seed, "thermal", index),
        )
        t0 = self.timings.add("thermal_shading", t0)
        labels, boxes = self._labels(view, self.thermal, stamp_ns, cfg.frame_id)
        self.timings.add("thermal_ground_truth", t0)
        return ThermalFrame(
            stamp_ns, counts, labels, boxes, self.thermal.camera_info(stamp_ns, cfg.frame_id)
        )
