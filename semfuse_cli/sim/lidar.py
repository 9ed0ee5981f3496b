"""The spinning LiDAR: one organized sweep of ``beams x columns`` returns.

Column ``c`` fires at ``stamp + c * period / columns`` from the sensor pose *at that time*
(the platform moves during the sweep, and nothing is deskewed): its rays leave
``T_map_lidar(t_c)`` along the fixed beam directions, and each return is published in the
sensor frame of its own column time, ``p = r * d(row, c)``, exactly as a real spinning
sensor reports it. The moving agents are posed at ``dynamic_slices`` instants per sweep.

Beam directions (``os_lidar`` convention): row 0 is the top beam; column ``c`` looks at
azimuth ``-2 pi c / W`` (clockwise rotation seen from above, column 0 along ``+x`` of
``os_lidar``, which the driver's extrinsic turns to face backwards).

Return model, per ray hitting a surface at range ``r`` with reflectance ``rho`` (NIR) and
incidence cosine ``cos``: it is detected when ``r <= max_range * sqrt(rho * cos / 0.8)``
(the SNR of a diffuse target falls as ``rho cos / r^2``; retro-reflectors reach the maximum),
``r >= min_range`` and a dropout draw passes; the range gets Gaussian noise; ``intensity``
(signal) ``~ rho cos / r^2``; ``reflectivity`` is Ouster's calibrated code (``100 rho`` for
diffuse surfaces, 101..255 for retro-reflectors); ``ambient`` is the sun-lit NIR background.
"""

from __future__ import annotations

from dataclasses import KW_ONLY, dataclass

import numpy as np

from semfuse_cli._arrays import F32, F64, I64, U8, U16, U32, Array, Bool, Floats
from semfuse_cli.sim._linalg import dot3
from semfuse_cli.sim.classes import class_ids
from semfuse_cli.sim.config import LidarConfig
from semfuse_cli.sim.materials import MaterialTable
from semfuse_cli.sim.raycast import SceneCaster
from semfuse_cli.sim.rng import stream
from semfuse_cli.sim.shadows import ShadowMap
from semfuse_cli.sim.trajectory import Trajectory

# ouster-ros ``ouster_ros::Point`` layout (point_step 48), as in the real recordings
OUSTER_OFFSETS: dict[str, int] = {
    "x": 0,
    "y": 4,
    "z": 8,
    "intensity": 16,
    "t": 20,
    "reflectivity": 24,
    "ring": 26,
    "ambient": 28,
    "range": 32,
}
OUSTER_POINT_STEP = 48
_SIGNAL_SCALE = 6.0e4  # photons of a 100 % target at 1 m, head-on
_AMBIENT_SCALE = 1400.0
_SKY_AMBIENT = 160.0


@dataclass(frozen=True, slots=True, eq=False)
class LidarModel:
    """Fixed geometry of a LiDAR: ``directions (H, W, 3) float32`` unit beam directions in
    the sensor frame and ``column_offsets_ns (W,) int64`` firing times within a sweep."""

    config: LidarConfig
    directions: F32
    column_offsets_ns: I64

    @property
    def shape(self) -> tuple[int, int]:
        return self.config.beams, self.config.columns


def lidar_model(config: LidarConfig) -> LidarModel:
    """Beam directions and column times of ``config``."""
    el = np.radians(np.asarray(config.beam_altitudes_deg, np.float64))[:, None]
    w = config.columns
    az = -2.0 * np.pi * np.arange(w, dtype=np.float64)[None, :] / w
    d = np.stack(
        [
            np.cos(el) * np.cos(az),
            np.cos(el) * np.sin(az),
            np.broadcast_to(np.sin(el), (el.shape[0], w)),
        ],
        -1,
    )
    offsets = (np.arange(w, dtype=np.int64) * config.period_ns) // w
    return LidarModel(config, d.astype(np.float32), offsets)


@dataclass(frozen=True, slots=True, eq=False)
class Sweep:
    """One simulated sweep, row-major ``(H, W)`` flattened to ``N = H * W``.

    Attributes:
        stamp_ns: time of column 0.
        shape: ``(H, W)``.
        fields: the ouster-ros point fields by name, ``(N,)`` each: ``x y z intensity``
            float32, ``t`` uint32 ns since ``stamp_ns``, ``reflectivity ring ambient``
            uint16, ``range`` uint32 mm. Invalid returns: ``x = y = z = 0``, ``range = 0``.
        valid: ``(N,) bool``.
        labels: ``(N,) uint8`` fused class of each return (``unlabeled`` where invalid).
        instance: ``(N,) uint32`` object instance (0 for stuff and invalid returns).
        world_points: ``(M, 3) float32`` the noise-free hit points of the valid returns in
            ``map`` (for the annotated map); ``world_labels (M,) uint8``.
    """

    stamp_ns: int
    shape: tuple[int, int]
    fields: dict[str, Array]
    valid: Bool
    labels: U8
    instance: U32
    world_points: F32
    world_labels: U8


@dataclass(frozen=True, slots=True, eq=False)
class _Cast:
    """One sweep's rays ``(N, 6) float32`` and hits: distance ``(N,)``, attribute-table row
    ``(N,) int64`` and normal ``(N, 3)``."""

    rays: F32
    distance: F32
    triangle: I64
    normal: F32


def sweep_poses(model: LidarModel, trajectory: Trajectory, t_base_lidar: F64, stamp_ns: int) -> F64:
    """``(W, 4, 4)`` ``T_map_lidar`` at every column's firing time."""
    poses = trajectory.poses(stamp_ns + model.column_offsets_ns)
    return np.asarray(poses @ t_base_lidar, np.float64)


@dataclass(frozen=True, slots=True, eq=False)
class LidarSim:
    """Simulates the sweeps of one LiDAR on the platform.

    ``shadow_map`` (optional) darkens the ambient (sun-lit NIR background) in cast shadows.
    """

    model: LidarModel
    caster: SceneCaster
    trajectory: Trajectory
    t_base_lidar: F64
    _: KW_ONLY
    seed: int
    materials: MaterialTable
    sun: F64
    shadow_map: ShadowMap | None = None

    def sweep(self, stamp_ns: int, index: int) -> Sweep:
        """The sweep starting at ``stamp_ns`` (``index`` picks its noise draws)."""
        return self._returns(stamp_ns, index, self._cast(stamp_ns))

    def _cast(self, stamp_ns: int) -> _Cast:
        """Rays of every beam from its column's pose, and their hits."""
        model, caster = self.model, self.caster
        cfg = model.config
        h, w = model.shape
        poses = sweep_poses(model, self.trajectory, self.t_base_lidar, stamp_ns)
        rot, origin = poses[:, :3, :3], poses[:, :3, 3]
        rays = np.empty((h, w, 6), np.float32)
        rays[..., :3] = origin[None, :, :]
        d = model.directions
        r32 = rot.astype(np.float32)
        for i in range(3):  # each beam rotated by its own column's pose
            rays[..., 3 + i] = (
                r32[None, :, i, 0] * d[..., 0]
                + r32[None, :, i, 1] * d[..., 1]
                + r32[None, :, i, 2] * d[..., 2]
            )
        dist = np.empty((h, w), np.float32)
        tri = np.empty((h, w), np.int64)
        normal = np.empty((h, w, 3), np.float32)
        for cols in np.array_split(np.arange(w), cfg.dynamic_slices):
            c0, c1 = int(cols[0]), int(cols[-1]) + 1
            offsets = model.column_offsets_ns
            t_s = (
                stamp_ns + (offsets[c0] + offsets[c1 - 1]) // 2 - self.trajectory.start_ns
            ) * 1e-9
            # only agents within reach of this slice's rays go into the agents' scene
            centres, radii = caster.scene.actors.bounding_spheres(t_s)
            gap = np.linalg.norm(centres - origin[(c0 + c1) // 2], axis=1) - radii
            sub = np.ascontiguousarray(rays[:, c0:c1].reshape(-1, 6))
            hits = caster.cast_rays(sub, t_s, agents=gap <= cfg.max_range_m)
            dist[:, c0:c1] = hits.distance.reshape(h, c1 - c0)
            tri[:, c0:c1] = hits.triangle.reshape(h, c1 - c0)
            normal[:, c0:c1] = hits.normal.reshape(h, c1 - c0, 3)
        return _Cast(rays.reshape(-1, 6), dist.ravel(), tri.ravel(), normal.reshape(-1, 3))

    def _ambient(
        self,
        cast: _Cast,
        hit: Bool,
        rho: Floats,
        rng: np.random.Generator,
    ) -> Floats:
        """The ambient (near-infrared daylight) channel: the NIR albedo lit by the sun
        (shadowed where the shadow map says so), the sky where nothing was hit, noise."""
        rays, dist, normal = cast.rays, cast.distance, cast.normal
        lit = np.clip(dot3(normal, self.sun), 0.0, 1.0)
        if self.shadow_map is not None:
            idx = np.flatnonzero(hit & (lit > 0))
            world_pts = rays[idx, :3] + rays[idx, 3:] * dist[idx, None]
            lit[idx] *= self.shadow_map.lit(world_pts, lit[idx])
        albedo_nir = np.where(hit, rho, 0.0)
        ambient = np.where(hit, _AMBIENT_SCALE * albedo_nir * (0.25 + 0.75 * lit), _SKY_AMBIENT)
        noise = rng.standard_normal(dist.shape[0], dtype=np.float32)
        out: Floats = np.clip(ambient * (1.0 + 0.08 * noise), 0, 65535)
        return out

    def _returns(self, stamp_ns: int, index: int, cast: _Cast) -> Sweep:
        """The return model (see the module docstring) applied to the cast rays."""
        rays, dist, tri, normal = cast.rays, cast.distance, cast.triangle, cast.normal
        model, caster, materials = self.model, self.caster, self.materials
        cfg, ids = model.config, class_ids()
        n = model.shape[0] * model.shape[1]
        rng = stream(self.seed, "lidar", index)
        mat = caster.material[tri]
        rho = materials.nir_reflectivity[mat]
        retro = materials.retroreflective[mat]
        dirs = rays[:, 3:]
        cos = np.clip(
            -(normal[:, 0] * dirs[:, 0] + normal[:, 1] * dirs[:, 1] + normal[:, 2] * dirs[:, 2]),
            0.0,
            1.0,
        )
        hit = np.isfinite(dist)
        limit = np.where(
            retro, cfg.max_range_m, cfg.max_range_m * np.sqrt(np.minimum(rho * cos / 0.8, 1.0))
        )
        drop = rng.random(n, dtype=np.float32) < (cfg.dropout_prob + materials.lidar_dropout[mat])
        valid = hit & (dist >= cfg.min_range_m) & (dist <= limit) & ~drop
        noisy = dist + rng.standard_normal(n, dtype=np.float32) * np.float32(cfg.range_noise_m)
        range_mm = np.where(valid, np.round(np.maximum(noisy, 0.0) * 1000.0), 0.0).astype(np.uint32)
        valid &= range_mm > 0
        r_m = range_mm.astype(np.float32) / np.float32(1000.0)
        xyz = model.directions.reshape(-1, 3) * r_m[:, None]
        safe = np.where(valid, np.maximum(dist, 1.0), 1.0)
        signal = _SIGNAL_SCALE * np.where(retro, 5.0, rho) * cos / safe**2
        signal = np.clip(
            signal + np.sqrt(signal) * rng.standard_normal(n, dtype=np.float32), 0, 65535
        )
        intensity = np.where(valid, np.round(signal), 0.0).astype(np.float32)
        refl = np.where(
            retro, np.clip(200 + 55 * cos, 101, 255), np.clip(np.round(100 * rho), 1, 100)
        )
        reflectivity = np.where(valid, refl, 0).astype(np.uint16)
        ambient = self._ambient(cast, hit, rho, rng)
        labels = np.where(valid, caster.class_id[tri], ids.unlabeled).astype(np.uint8)
        instance = np.where(valid, caster.instance[tri], 0).astype(np.uint32)
        world = rays[valid, :3] + rays[valid, 3:] * dist[valid, None]
        fields = _driver_fields(
            model,
            xyz,
            intensity=intensity,
            reflectivity=reflectivity,
            ambient=ambient,
            range_mm=range_mm,
        )
        return Sweep(
            stamp_ns=stamp_ns,
            shape=model.shape,
            fields=fields,
            valid=valid,
            labels=labels,
            instance=instance,
            world_points=world.astype(np.float32),
            world_labels=labels[valid],
        )


def _driver_fields(
    model: LidarModel,
    xyz: Floats,
    *,
    intensity: F32,
    reflectivity: U16,
    ambient: Floats,
    range_mm: U32,
) -> dict[str, Array]:
    """The organized cloud's fields as an Ouster driver writes them."""
    h, w = model.shape
    return {
        "x": xyz[:, 0].astype(np.float32),
        "y": xyz[:, 1].astype(np.float32),
        "z": xyz[:, 2].astype(np.float32),
        "intensity": intensity,
        "t": np.broadcast_to(model.column_offsets_ns[None, :], (h, w)).ravel().astype(np.uint32),
        "reflectivity": reflectivity,
        "ring": np.repeat(np.arange(h, dtype=np.uint16), w),
        "ambient": ambient.astype(np.uint16),
        "range": range_mm,
    }
