"""Triangle meshes with per-triangle semantics, and the primitives the scene is made of.

A :class:`Part` is bare geometry (float64 vertices, int triangles) in some local frame;
:class:`MeshBuilder` collects parts with their class, material, instance and albedo and
concatenates them into one :class:`Mesh` for ray casting. Winding is not relied upon: the
shading flips every normal to face the ray.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from semfuse_cli._arrays import F32, F64, I64, U8, U32


@dataclass(frozen=True, slots=True, eq=False)
class Part:
    """Geometry only: ``vertices (V, 3) float64``, ``triangles (T, 3) int64``."""

    vertices: F64
    triangles: I64

    def moved(self, offset: ArrayLike) -> Part:
        return Part(self.vertices + np.asarray(offset, np.float64), self.triangles)

    def rotated_z(self, yaw: float) -> Part:
        c, s = np.cos(yaw), np.sin(yaw)
        rot = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
        return Part(self.vertices @ rot.T, self.triangles)

    def rotated_y(self, pitch: float) -> Part:
        c, s = np.cos(pitch), np.sin(pitch)
        rot = np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])
        return Part(self.vertices @ rot.T, self.triangles)

    def placed(self, x: float, y: float, z: float, yaw: float = 0.0) -> Part:
        """Rotate about z, then move to ``(x, y, z)``."""
        return self.rotated_z(yaw).moved((x, y, z))

    @property
    def num_triangles(self) -> int:
        return int(self.triangles.shape[0])


def merge(parts: list[Part]) -> Part:
    """One part from several (triangle indices re-based)."""
    offsets = np.cumsum([0] + [p.vertices.shape[0] for p in parts[:-1]])
    return Part(
        np.concatenate([p.vertices for p in parts]),
        np.concatenate([p.triangles + o for p, o in zip(parts, offsets, strict=True)]),
    )


_BOX_TRIS = np.array(
    [
        [0, 1, 2],
        [0, 2, 3],
        [4, 6, 5],
        [4, 7, 6],  # bottom, top
        [0, 4, 5],
        [0, 5, 1],
        [1, 5, 6],
        [1, 6, 2],
        [2, 6, 7],
        [2, 7, 3],
        [3, 7, 4],
        [3, 4, 0],
    ],
    dtype=np.int64,
)


def box(sx: float, sy: float, sz: float, *, bottom: bool = True) -> Part:
    """Axis-aligned box centred on the z axis, from ``z = 0`` up to ``sz``."""
    x, y = sx / 2.0, sy / 2.0
    v = np.array(
        [
            [-x, -y, 0],
            [x, -y, 0],
            [x, y, 0],
            [-x, y, 0],
            [-x, -y, sz],
            [x, -y, sz],
            [x, y, sz],
            [-x, y, sz],
        ],
        dtype=np.float64,
    )
    return Part(v, _BOX_TRIS if bottom else _BOX_TRIS[2:])


def boxes(centers: ArrayLike, sizes: ArrayLike, yaws: ArrayLike | None = None) -> Part:
    """Many boxes at once: ``centers (N, 3)`` of their bottom faces, ``sizes (N, 3)``."""
    c = np.asarray(centers, np.float64).reshape(-1, 3)
    s = np.asarray(sizes, np.float64).reshape(-1, 3)
    unit = box(1.0, 1.0, 1.0)
    v = unit.vertices[None] * s[:, None, :]
    if yaws is not None:
        yaw = np.asarray(yaws, np.float64).reshape(-1)
        cs, sn = np.cos(yaw)[:, None], np.sin(yaw)[:, None]
        vx, vy = v[..., 0].copy(), v[..., 1].copy()
        v[..., 0], v[..., 1] = cs * vx - sn * vy, sn * vx + cs * vy
    v = v + c[:, None, :]
    tris = unit.triangles[None] + 8 * np.arange(len(c))[:, None, None]
    return Part(v.reshape(-1, 3), tris.reshape(-1, 3))


def quad(x0: float, y0: float, x1: float, y1: float, z: float) -> Part:
    """Horizontal rectangle ``[x0, x1] x [y0, y1]`` at height ``z``."""
    v = np.array([[x0, y0, z], [x1, y0, z], [x1, y1, z], [x0, y1, z]], dtype=np.float64)
    return Part(v, np.array([[0, 1, 2], [0, 2, 3]], dtype=np.int64))


def quads(corners: ArrayLike) -> Part:
    """Many planar quads from ``corners (N, 4, 3)`` (in order around each quad)."""
    c = np.asarray(corners, np.float64).reshape(-1, 4, 3)
    base = 4 * np.arange(len(c))[:, None, None]
    tris = np.array([[0, 1, 2], [0, 2, 3]], dtype=np.int64)[None] + base
    return Part(c.reshape(-1, 3), tris.reshape(-1, 3))


def cylinder(radius: float, height: float, segments: int = 8, *, top: bool = True) -> Part:
    """Vertical cylinder on the z axis from ``z = 0`` to ``height``."""
    return frustum(radius, radius, height, segments, top=top)


def frustum(r0: float, r1: float, height: float, segments: int = 8, *, top: bool = True) -> Part:
    """Vertical truncated cone: radius ``r0`` at ``z = 0``, ``r1`` at ``height``."""
    a = 2.0 * np.pi * np.arange(segments) / segments
    ring = np.stack([np.cos(a), np.sin(a), np.zeros_like(a)], 1)
    bottom = ring * [r0, r0, 0.0]
    upper = ring * [r1, r1, 0.0] + [0.0, 0.0, height]
    i = np.arange(segments)
    j = (i + 1) % segments
    sides = np.concatenate(
        [np.stack([i, j, j + segments], 1), np.stack([i, j + segments, i + segments], 1)]
    )
    verts = [bottom, upper]
    tris = [sides]
    if top:
        verts.append(np.array([[0.0, 0.0, height]]))
        tris.append(np.stack([i + segments, j + segments, np.full_like(i, 2 * segments)], 1))
    return Part(np.concatenate(verts), np.concatenate(tris).astype(np.int64))


def ellipsoid(rx: float, ry: float, rz: float, rings: int = 6, segments: int = 10) -> Part:
    """Closed UV ellipsoid centred at the origin."""
    lat = np.pi * np.arange(1, rings) / rings  # interior rings, poles added separately
    lon = 2.0 * np.pi * np.arange(segments) / segments
    sl, cl = np.sin(lat)[:, None], np.cos(lat)[:, None]
    ring = np.stack([sl * np.cos(lon), sl * np.sin(lon), np.repeat(cl, segments, axis=1)], -1)
    v = np.concatenate([[[0.0, 0.0, 1.0]], ring.reshape(-1, 3), [[0.0, 0.0, -1.0]]]) * [rx, ry, rz]
    n_r = rings - 1
    south = 1 + n_r * segments
    k = np.arange(segments)
    k1 = (k + 1) % segments
    tris = [np.stack([np.zeros_like(k), 1 + k, 1 + k1], 1)]
    for r in range(n_r - 1):
        a, b = 1 + r * segments + k, 1 + r * segments + k1
        c, d = a + segments, b + segments
        tris += [np.stack([a, c, b], 1), np.stack([b, c, d], 1)]
    last = 1 + (n_r - 1) * segments
    tris.append(np.stack([last + k, np.full_like(k, south), last + k1], 1))
    return Part(v, np.concatenate(tris).astype(np.int64))


def prism_roof(sx: float, sy: float, height: float) -> Part:
    """Gable roof over an ``sx x sy`` footprint, ridge along x, from ``z = 0`` to ``height``."""
    x, y = sx / 2.0, sy / 2.0
    v = np.array(
        [[-x, -y, 0], [x, -y, 0], [x, y, 0], [-x, y, 0], [-x, 0, height], [x, 0, height]],
        dtype=np.float64,
    )
    t = np.array([[0, 1, 5], [0, 5, 4], [3, 4, 5], [3, 5, 2], [0, 4, 3], [1, 2, 5]], dtype=np.int64)
    return Part(v, t)


def heightfield(
    x0: float,
    y0: float,
    x1: float,
    y1: float,
    cell: float,
    *,
    height: F64 | None = None,
) -> Part:
    """A grid over ``[x0, x1] x [y0, y1]``; ``height (ny+1, nx+1)`` or flat at 0."""
    nx = max(1, round((x1 - x0) / cell))
    ny = max(1, round((y1 - y0) / cell))
    xs, ys = np.meshgrid(np.linspace(x0, x1, nx + 1), np.linspace(y0, y1, ny + 1))
    zs = np.zeros_like(xs) if height is None else np.asarray(height, np.float64)
    v = np.stack([xs.ravel(), ys.ravel(), zs.ravel()], 1)
    idx = (np.arange(ny)[:, None] * (nx + 1) + np.arange(nx)[None, :]).ravel()
    a, b, c, d = idx, idx + 1, idx + nx + 1, idx + nx + 2
    t = np.concatenate([np.stack([a, b, d], 1), np.stack([a, d, c], 1)])
    return Part(v, t.astype(np.int64))


def grid_shape(x0: float, y0: float, x1: float, y1: float, cell: float) -> tuple[int, int]:
    """``(ny + 1, nx + 1)``: the height array :func:`heightfield` expects."""
    return max(1, round((y1 - y0) / cell)) + 1, max(1, round((x1 - x0) / cell)) + 1


@dataclass(frozen=True, slots=True, eq=False)
class Mesh:
    """Triangles with per-triangle semantics, ready for Open3D ray casting.

    Attributes:
        vertices: ``(V, 3) float32`` metres.
        triangles: ``(T, 3) uint32`` vertex indices.
        class_id: ``(T,) uint8`` fused-taxonomy class.
        material: ``(T,) uint8`` index into :data:`semfuse_cli.sim.materials.MATERIALS`.
        instance: ``(T,) uint32`` object instance (0 = stuff without instances).
        albedo: ``(T, 3) float32`` linear RGB reflectance in ``[0, 1]``.
    """

    vertices: F32
    triangles: U32
    class_id: U8
    material: U8
    instance: U32
    albedo: F32

    @property
    def num_triangles(self) -> int:
        return int(self.triangles.shape[0])


class MeshBuilder:
    """Collects parts with their semantics; :meth:`build` concatenates them once."""

    def __init__(self) -> None:
        self._parts: list[Part] = []
        self._attrs: list[tuple[int, int, int, F32]] = []
        self._next_instance = 1

    def new_instance(self) -> int:
        """A fresh instance id (ids are dense, from 1, in creation order)."""
        out = self._next_instance
        self._next_instance += 1
        return out

    def add(
        self, part: Part, class_id: int, material: int, albedo: ArrayLike, instance: int = 0
    ) -> None:
        """Append ``part``; ``albedo`` is one RGB triple or one per triangle ``(T, 3)``."""
        if part.num_triangles == 0:
            return
        alb = np.broadcast_to(np.asarray(albedo, np.float32), (part.num_triangles, 3))
        self._parts.append(part)
        self._attrs.append((class_id, material, instance, alb))

    @property
    def num_triangles(self) -> int:
        return sum(p.num_triangles for p in self._parts)

    def build(self) -> Mesh:
        if not self._parts:
            return empty_mesh()
        geo = merge(self._parts)
        counts = [p.num_triangles for p in self._parts]
        return Mesh(
            vertices=geo.vertices.astype(np.float32),
            triangles=geo.triangles.astype(np.uint32),
            class_id=np.repeat([a[0] for a in self._attrs], counts).astype(np.uint8),
            material=np.repeat([a[1] for a in self._attrs], counts).astype(np.uint8),
            instance=np.repeat([a[2] for a in self._attrs], counts).astype(np.uint32),
            albedo=np.concatenate([a[3] for a in self._attrs]).astype(np.float32),
        )


def empty_mesh() -> Mesh:
    return Mesh(
        np.zeros((0, 3), np.float32),
        np.zeros((0, 3), np.uint32),
        np.zeros(0, np.uint8),
        np.zeros(0, np.uint8),
        np.zeros(0, np.uint32),
        np.zeros((0, 3), np.float32),
    )
