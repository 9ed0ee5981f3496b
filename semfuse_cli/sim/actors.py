"""Moving agents: rigid meshes that follow closed loops at constant speed.

All agents' meshes live in one :class:`~semfuse_cli.sim.mesh.Mesh` in their local frames;
:meth:`Actors.vertices_at` poses every agent at a time and transforms all vertices at once
(the triangles and their semantics never change), ready for a per-instant ray-casting scene.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from semfuse_cli._arrays import F32, F64, I32, I64, U8
from semfuse_cli.sim.mesh import Mesh, MeshBuilder, empty_mesh
from semfuse_cli.sim.paths import PathLoop
from semfuse_cli.sim.props import Piece

_TABLE_STEP_M = 0.05


@dataclass(frozen=True, slots=True, eq=False)
class LoopTable:
    """All loops resampled about every 5 cm and concatenated: loop ``k`` has ``samples[k]``
    rows from ``offset[k]`` of ``xy (M, 2)`` and heading ``cos_sin (M, 2)``, spaced
    ``step[k]`` metres over its arc length ``length[k]``."""

    step: F64
    xy: F64
    cos_sin: F64
    offset: I64
    samples: I64
    length: F64


def loop_table(loops: Sequence[PathLoop], step: float = _TABLE_STEP_M) -> LoopTable:
    """Resample ``loops`` for vectorized posing (linear interpolation between samples)."""
    xy, cs, offset, samples, length = [], [], [], [], []
    start = 0
    for loop in loops:
        n = max(2, int(np.ceil(loop.length / step)))
        # the last sample wraps to the first, so space samples over the exact length
        s = np.arange(n) * (loop.length / n)
        xy.append(loop.position(s))
        h = loop.heading(s)
        cs.append(np.stack([np.cos(h), np.sin(h)], 1))
        offset.append(start)
        samples.append(n)
        length.append(loop.length)
        start += n
    if not loops:
        return LoopTable(
            np.zeros(0),
            np.zeros((0, 2)),
            np.zeros((0, 2)),
            np.zeros(0, np.int64),
            np.zeros(0, np.int64),
            np.zeros(0),
        )
    lengths = np.asarray(length, np.float64)
    return LoopTable(
        lengths / np.asarray(samples),
        np.concatenate(xy),
        np.concatenate(cs),
        np.asarray(offset, np.int64),
        np.asarray(samples, np.int64),
        np.asarray(length, np.float64),
    )


@dataclass(frozen=True, slots=True, eq=False)
class Actors:
    """The moving agents of a scene.

    Attributes:
        mesh: every agent's mesh in its own frame (``x`` forward, ``z`` up), concatenated.
        vertex_actor: ``(V,) int32`` agent of each vertex.
        loops: the distinct loops agents follow.
        loop_index: ``(A,) int32`` loop of each agent.
        s0: ``(A,) float64`` arc length at the start of the flight (m).
        speed: ``(A,) float64`` m/s along the loop.
        z: ``(A,) float64`` height of the ground the agent moves on.
        class_id: ``(A,) uint8`` main class (for counts and reports).
        sphere_centre: ``(A, 3) float64`` centre of each agent's bounding sphere in its frame.
        sphere_radius: ``(A,) float64`` its radius.
        table: the loops resampled every 5 cm, for posing all agents at once.
    """

    mesh: Mesh
    vertex_actor: I32
    loops: tuple[PathLoop, ...]
    loop_index: I32
    s0: F64
    speed: F64
    z: F64
    class_id: U8
    sphere_centre: F64
    sphere_radius: F64
    table: LoopTable

    @property
    def count(self) -> int:
        return int(self.s0.shape[0])

    def placement(self, t_s: float) -> tuple[F64, F64]:
        """Positions ``(A, 3)`` and headings ``(A,)`` at ``t_s`` seconds after the start."""
        tab = self.table
        k = self.loop_index
        s = np.mod(self.s0 + self.speed * t_s, tab.length[k]) / tab.step[k]
        i0 = np.floor(s).astype(np.int64)
        frac = (s - i0)[:, None]
        n = tab.samples[k]
        base = tab.offset[k]
        a, b = base + i0 % n, base + (i0 + 1) % n
        xy = tab.xy[a] * (1.0 - frac) + tab.xy[b] * frac
        cs = tab.cos_sin[a] * (1.0 - frac) + tab.cos_sin[b] * frac
        pos = np.empty((self.count, 3))
        pos[:, :2] = xy
        pos[:, 2] = self.z
        return pos, np.arctan2(cs[:, 1], cs[:, 0])

    def bounding_spheres(self, t_s: float) -> tuple[F64, F64]:
        """World centres ``(A, 3)`` and radii ``(A,)`` of the agents at ``t_s``."""
        pos, yaw = self.placement(t_s)
        c, s = np.cos(yaw), np.sin(yaw)
        off = self.sphere_centre
        world = pos + np.stack(
            [c * off[:, 0] - s * off[:, 1], s * off[:, 0] + c * off[:, 1], off[:, 2]], 1
        )
        return world, self.sphere_radius

    def vertices_at(self, t_s: float) -> F32:
        """``(V, 3) float32`` world vertices of every agent at ``t_s`` seconds."""
        if self.count == 0:
            return np.zeros((0, 3), np.float32)
        pos, yaw = self.placement(t_s)
        c, s = np.cos(yaw)[self.vertex_actor], np.sin(yaw)[self.vertex_actor]
        local = self.mesh.vertices.astype(np.float64)
        out = np.empty_like(local)
        out[:, 0] = c * local[:, 0] - s * local[:, 1]
        out[:, 1] = s * local[:, 0] + c * local[:, 1]
        out[:, 2] = local[:, 2]
        out += pos[self.vertex_actor]
        return out.astype(np.float32)


class ActorBuilder:
    """Collects agents (several pieces each, possibly several instances, e.g. a cyclist)."""

    def __init__(self, mesh_builder_instances: MeshBuilder) -> None:
        # Instance ids are shared with the static scene so that every object is unique.
        self._ids = mesh_builder_instances
        self._mesh = MeshBuilder()
        self._vertex_counts: list[int] = []
        self._loops: list[PathLoop] = []
        self._loop_of: list[int] = []
        self._s0: list[float] = []
        self._speed: list[float] = []
        self._z: list[float] = []
        self._cls: list[int] = []

    def add(
        self, groups: Sequence[Sequence[Piece]], loop: PathLoop, s0: float, speed: float, z: float
    ) -> list[int]:
        """One agent made of ``groups`` (each group one instance); returns the instance ids."""
        instances = []
        verts = 0
        for pieces in groups:
            inst = self._ids.new_instance()
            instances.append(inst)
            for p in pieces:
                self._mesh.add(p.part, p.class_id, p.material, p.albedo, inst)
                verts += p.part.vertices.shape[0]
        if loop not in self._loops:
            self._loops.append(loop)
        self._loop_of.append(self._loops.index(loop))
        self._vertex_counts.append(verts)
        self._s0.append(s0)
        self._speed.append(speed)
        self._z.append(z)
        self._cls.append(groups[0][0].class_id)
        return instances

    def build(self) -> Actors:
        mesh = self._mesh.build() if self._vertex_counts else empty_mesh()
        n = len(self._vertex_counts)
        centre = np.zeros((n, 3))
        radius = np.zeros(n)
        if n:
            starts = np.concatenate([[0], np.cumsum(self._vertex_counts)])
            v = mesh.vertices.astype(np.float64)
            lo = np.minimum.reduceat(v, starts[:-1], axis=0)
            hi = np.maximum.reduceat(v, starts[:-1], axis=0)
            centre = (lo + hi) / 2.0
            owner = np.repeat(np.arange(n), self._vertex_counts)
            d = np.linalg.norm(v - centre[owner], axis=1)
            radius = np.maximum.reduceat(d, starts[:-1]) + 0.05
        return Actors(
            mesh=mesh,
            vertex_actor=np.repeat(np.arange(n), self._vertex_counts).astype(np.int32),
            loops=tuple(self._loops),
            loop_index=np.asarray(self._loop_of, np.int32),
            s0=np.asarray(self._s0, np.float64),
            speed=np.asarray(self._speed, np.float64),
            z=np.asarray(self._z, np.float64),
            class_id=np.asarray(self._cls, np.uint8),
            sphere_centre=centre,
            sphere_radius=radius,
            table=loop_table(self._loops),
        )
