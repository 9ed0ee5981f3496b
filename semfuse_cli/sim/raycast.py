"""Ray casting against the scene with Open3D's ``RaycastingScene`` (Embree).

The static geometry is one BVH built once. The moving agents are posed at an instant and
cast as a second, small scene built for that instant; each ray keeps the nearer of its two
hits. Building that BVH dominates the agents' cost, so callers pass
the subset of agents that can matter (those in a camera's view, or within the LiDAR's range)
and a mask of the rays that may hit them. Triangle attributes of both scenes live in one
table (static triangles first, then the agents', then one "sky" row for misses), so every
per-ray lookup is a single gather.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import open3d as o3d

from semfuse_cli._arrays import F32, I64, U32, Array, Bool
from semfuse_cli.sim.classes import class_ids
from semfuse_cli.sim.scene import Scene

_INVALID = np.uint32(0xFFFFFFFF)


@dataclass(frozen=True, slots=True, eq=False)
class Hits:
    """Where each of ``N`` rays ended.

    Attributes:
        distance: ``(N,) float32`` along the (unit) ray; ``inf`` for a miss.
        triangle: ``(N,) int64`` row in the caster's attribute table (misses: the sky row).
        normal: ``(N, 3) float32`` unit surface normal facing the ray origin (0 for misses).
    """

    distance: F32
    triangle: I64
    normal: F32

    @property
    def hit(self) -> Bool:
        return np.isfinite(self.distance)


def _tensor(a: Array) -> o3d.core.Tensor:
    return o3d.core.Tensor.from_numpy(np.ascontiguousarray(a))


def _scene(vertices: F32, triangles: U32, threads: int) -> o3d.t.geometry.RaycastingScene:
    scene = o3d.t.geometry.RaycastingScene(nthreads=threads)
    if triangles.shape[0]:
        scene.add_triangles(_tensor(vertices.astype(np.float32)), _tensor(triangles))
    return scene


@dataclass(frozen=True, slots=True, eq=False)
class _AgentScene:
    """The agents' BVH at one instant; ``rows (T_sub,)`` maps its triangles to table rows."""

    scene: o3d.t.geometry.RaycastingScene
    rows: I64


class SceneCaster:
    """Casts rays into a :class:`~semfuse_cli.sim.scene.Scene` at given instants.

    Attributes (read-only tables, one row per triangle, static then agents, then sky):
        class_id ``(T+1,) uint8``, material ``(T+1,) uint8``, instance ``(T+1,) uint32``,
        albedo ``(T+1, 3) float32``.
    """

    def __init__(self, scene: Scene, threads: int = 0) -> None:
        self.scene = scene
        self.threads = threads  # 0 = every core
        static, agents = scene.static, scene.actors.mesh
        self._static = _scene(static.vertices, static.triangles, threads)
        self._n_static = static.num_triangles
        self.sky_row = self._n_static + agents.num_triangles
        ids = class_ids()
        self.class_id = np.concatenate([static.class_id, agents.class_id, [ids.sky]]).astype(
            np.uint8
        )
        self.material = np.concatenate([static.material, agents.material, [0]]).astype(np.uint8)
        self.instance = np.concatenate([static.instance, agents.instance, [0]]).astype(np.uint32)
        self.albedo = np.concatenate([static.albedo, agents.albedo, np.zeros((1, 3), np.float32)])
        # triangles of agent a: rows _tri_start[a] .. _tri_start[a + 1] of the agents' mesh
        tri_agent = (
            scene.actors.vertex_actor[agents.triangles[:, 0]]
            if agents.num_triangles
            else np.zeros(0, np.int32)
        )
        counts = np.bincount(tri_agent, minlength=scene.actors.count)
        self._tri_start = np.concatenate([[0], np.cumsum(counts)]).astype(np.int64)
        self._cache_key: tuple[float, bytes] | None = None
        self._cache: _AgentScene | None = None
        self.builds = 0

    def _agents_at(self, t_s: float, agents: Bool | None) -> _AgentScene | None:
        """The scene of the selected agents (all if None) at ``t_s``, cached per request."""
        actors = self.scene.actors
        chosen = np.flatnonzero(agents) if agents is not None else np.arange(actors.count)
        if chosen.size == 0:
            return None
        key = (t_s, chosen.tobytes())
        if self._cache_key != key or self._cache is None:
            starts, ends = self._tri_start[chosen], self._tri_start[chosen + 1]
            sizes = ends - starts
            local = np.repeat(starts - np.cumsum(sizes) + sizes, sizes) + np.arange(
                int(sizes.sum())
            )
            verts = actors.vertices_at(t_s)
            tris = np.ascontiguousarray(actors.mesh.triangles[local])
            self._cache = _AgentScene(_scene(verts, tris, self.threads), local + self._n_static)
            self._cache_key = key
            self.builds += 1
        return self._cache

    def cast_rays(
        self,
        rays: F32,
        t_s: float,
        near_agents: Bool | None = None,
        agents: Bool | None = None,
    ) -> Hits:
        """Cast ``rays (N, 6) float32`` (origin, unit direction) at ``t_s`` seconds.

        ``near_agents (N,) bool`` limits the agents' cast to the rays that may hit one, and
        ``agents (A,) bool`` to the agents that may be hit (conservative culls computed by
        the caller); None casts every ray against every agent.
        """
        res = self._static.cast_rays(_tensor(rays), nthreads=self.threads)
        dist = res["t_hit"].numpy()
        prim = res["primitive_ids"].numpy().astype(np.int64)
        normal = res["primitive_normals"].numpy()
        prim[prim == _INVALID] = self.sky_row
        idx = None if near_agents is None else np.flatnonzero(near_agents)
        dynamic = self._agents_at(t_s, agents) if idx is None or idx.size else None
        if dynamic is not None:
            sub = rays if idx is None else rays[idx]
            res_d = dynamic.scene.cast_rays(_tensor(sub), nthreads=self.threads)
            dist_d = res_d["t_hit"].numpy()
            ray_idx = np.arange(rays.shape[0]) if idx is None else idx
            nearer = dist_d < dist[ray_idx]
            if np.any(nearer):
                win = ray_idx[nearer]
                dist = dist.copy()
                dist[win] = dist_d[nearer]
                prim[win] = dynamic.rows[res_d["primitive_ids"].numpy()[nearer].astype(np.int64)]
                normal = normal.copy()
                normal[win] = res_d["primitive_normals"].numpy()[nearer]
        # face the ray: Embree's normal follows the winding, which we do not rely on
        d = rays[:, 3:]
        facing = normal[:, 0] * d[:, 0] + normal[:, 1] * d[:, 1] + normal[:, 2] * d[:, 2]
        normal = np.where((facing > 0)[:, None], -normal, normal).astype(np.float32)
        return Hits(distance=dist.astype(np.float32), triangle=prim, normal=normal)

    def agents_occlude(self, rays: F32, t_s: float, agents: Bool | None = None) -> Bool:
        """True where ``rays (N, 6)`` hit one of the ``agents`` posed at ``t_s`` (shadow
        rays; the static scene's shadows come from :mod:`semfuse_cli.sim.shadows`)."""
        dynamic = self._agents_at(t_s, agents) if rays.shape[0] else None
        if dynamic is None:
            return np.zeros(rays.shape[0], np.bool_)
        hit = dynamic.scene.test_occlusions(_tensor(rays), nthreads=self.threads).numpy()
        return np.asarray(hit.astype(np.bool_))
