"""Sun shadows: a shadow map of the static scene, plus ray tests against nearby agents.

The static scene never moves and neither does the sun, so its shadows are computed once:
rays cast down along ``-sun`` from a plane above the scene on a regular grid (orthographic
light view) store the distance to the first surface. A point is lit when it is no deeper
along the sun direction than that surface (plus a slope-scaled bias against self-shadowing
acne). Moving agents are few and small: only the pixels near their swept shadow volumes
cast a real shadow ray against the agents' scene. This replaces one full shadow ray per
pixel, the costliest step of a colour frame, by a gather.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import open3d as o3d

from semfuse_cli._arrays import F32, F64, Bool
from semfuse_cli.sim._linalg import dot3
from semfuse_cli.sim.mesh import Mesh

_MAX_CELLS = 24_000_000
_CHUNK = 1_000_000


@dataclass(frozen=True, slots=True, eq=False)
class ShadowMap:
    """Orthographic depth map of the static scene seen from the sun.

    Attributes:
        sun: ``(3,)`` unit vector towards the sun; ``e1``, ``e2`` span the map plane.
        top: offset of the map plane along ``sun``; a point's light depth is
            ``top - p . sun``.
        u0, v0, cell: grid origin and cell size (m) in plane coordinates.
        depth: ``(nv, nu) float32`` light depth of the first surface (inf: none).
    """

    sun: F64
    e1: F64
    e2: F64
    top: float
    u0: float
    v0: float
    cell: float
    depth: F32

    def lit(self, points: F32, cos_sun: F32) -> Bool:
        """``(N,) bool``: not shadowed by the static scene (points facing the sun)."""
        u = (dot3(points, self.e1) - np.float32(self.u0)) / np.float32(self.cell)
        v = (dot3(points, self.e2) - np.float32(self.v0)) / np.float32(self.cell)
        nv, nu = self.depth.shape
        iu = np.clip(u.astype(np.int64), 0, nu - 1)
        iv = np.clip(v.astype(np.int64), 0, nv - 1)
        inside = (u >= 0) & (u < nu) & (v >= 0) & (v < nv)
        depth = np.float32(self.top) - dot3(points, self.sun)
        tan = np.sqrt(np.maximum(1.0 - cos_sun * cos_sun, 0.0)) / np.maximum(cos_sun, 0.1)
        bias = np.float32(0.05) + np.float32(1.5 * self.cell) * np.minimum(tan, 8.0)
        return np.asarray(~inside | (depth <= self.depth[iv, iu] + bias), np.bool_)


def build_shadow_map(static: Mesh, sun: F64, *, cell: float = 0.08, threads: int = 0) -> ShadowMap:
    """Cast the static scene's shadow map (cell grows when the scene is very large)."""
    s = np.asarray(sun, np.float64) / np.linalg.norm(sun)
    helper = np.array([0.0, 0.0, 1.0]) if abs(s[2]) < 0.99 else np.array([1.0, 0.0, 0.0])
    e1 = np.cross(helper, s)
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(s, e1)
    lo, hi = static.vertices.min(axis=0), static.vertices.max(axis=0)
    corners = np.array(
        [[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])],
        np.float64,
    )
    u, v, w = corners @ e1, corners @ e2, corners @ s
    area = (u.max() - u.min()) * (v.max() - v.min())
    cell = max(cell, float(np.sqrt(area / _MAX_CELLS)))
    nu, nv = (
        int(np.ceil((u.max() - u.min()) / cell)) + 1,
        int(np.ceil((v.max() - v.min()) / cell)) + 1,
    )
    top = float(w.max()) + 1.0
    scene = o3d.t.geometry.RaycastingScene(nthreads=threads)
    scene.add_triangles(
        o3d.core.Tensor.from_numpy(static.vertices), o3d.core.Tensor.from_numpy(static.triangles)
    )
    depth = np.empty(nu * nv, np.float32)
    # cell centres, row-major over (v, u)
    for start in range(0, nu * nv, _CHUNK):
        k = np.arange(start, min(start + _CHUNK, nu * nv))
        cu = u.min() + (k % nu + 0.5) * cell
        cv = v.min() + (k // nu + 0.5) * cell
        rays = np.empty((k.size, 6), np.float32)
        rays[:, :3] = top * s + cu[:, None] * e1 + cv[:, None] * e2
        rays[:, 3:] = -s
        depth[start : start + k.size] = scene.cast_rays(
            o3d.core.Tensor.from_numpy(rays), nthreads=threads
        )["t_hit"].numpy()
    return ShadowMap(s, e1, e2, top, float(u.min()), float(v.min()), cell, depth.reshape(nv, nu))
