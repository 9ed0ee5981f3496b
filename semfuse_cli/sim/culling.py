"""Which rays and which agents matter for one camera frame (conservative culls).

Casting every pixel against the agents' scene would double a frame's ray-casting cost, and
building that scene costs about as much as casting it. Bounding spheres of the agents (and
of the volumes their shadows are cast from) are tested against 8 x 8 pixel blocks of the
camera's ray table: a block is kept when the angle between its mean ray and a sphere's
centre is below the sphere's angular radius plus the block's own. Only kept pixels are
cast against the agents, and only agents whose spheres are in view are put into the scene.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from semfuse_cli._arrays import F64, I64, Bool
from semfuse_cli.sim.actors import Actors
from semfuse_cli.sim.camera import CameraModel

_MAX_SHADOW_STEPS = 16


@dataclass(frozen=True, slots=True, eq=False)
class AgentCull:
    """``pixels (H * W,) bool`` may see an agent; ``shadow_pixels (H * W,) bool`` may lie in
    an agent's shadow; ``agents (A,) bool`` may be seen or cast a shadow into view."""

    pixels: Bool
    shadow_pixels: Bool
    agents: Bool


def sphere_pixels(
    model: CameraModel,
    t_map_cam: F64,
    centres: F64,
    radii: F64,
) -> tuple[Bool, Bool]:
    """Pixels ``(H * W,) bool`` whose ray may meet one of the spheres, and which spheres
    ``(K,) bool`` may be seen at all."""
    n = model.rays.shape[0]
    k = centres.shape[0]
    if k == 0:
        return np.zeros(n, np.bool_), np.zeros(0, np.bool_)
    rel = (centres - t_map_cam[:3, 3]) @ t_map_cam[:3, :3]  # into the camera frame
    dist = np.linalg.norm(rel, axis=1)
    if np.any(dist <= radii):  # the camera is inside a sphere: anything goes
        return np.ones(n, np.bool_), np.ones(k, np.bool_)
    direction = rel / dist[:, None]
    size = np.arcsin(np.clip(radii / dist, 0.0, 1.0))
    # a sphere outside the cone around the optical axis that holds every pixel is not seen
    seen = direction[:, 2] >= np.cos(np.minimum(model.fov_angle + size, np.pi))
    if not np.any(seen):
        return np.zeros(n, np.bool_), seen
    d = direction[seen].astype(np.float32)
    a = size[seen].astype(np.float32)
    bd = model.block_dirs.astype(np.float32)
    b = model.block_angle.astype(np.float32)[:, None]
    cos = bd[:, :1] * d[:, 0] + bd[:, 1:2] * d[:, 1] + bd[:, 2:] * d[:, 2]  # (B, K)
    # angle <= a + b  <=>  cos(angle) >= cos(a + b) = cos a cos b - sin a sin b (a + b < pi)
    limit = np.cos(a)[None, :] * np.cos(b) - np.sin(a)[None, :] * np.sin(b)
    hit = (cos >= limit) | (a[None, :] + b >= np.float32(np.pi))
    seen[np.flatnonzero(seen)] = hit.any(axis=0)
    return np.asarray(hit.any(axis=1)[model.block_of_pixel], np.bool_), seen


def shadow_spheres(centres: F64, radii: F64, sun: F64) -> tuple[F64, F64, I64]:
    """Spheres covering the volume from which an agent blocks the sun: each bounding sphere
    swept from the agent down along ``-sun`` to the ground, one sphere per radius. Returns
    centres, radii and the agent each sphere belongs to."""
    length = (centres[:, 2] + radii) / max(float(sun[2]), 0.05)
    steps = np.minimum(np.ceil(length / radii).astype(np.int64), _MAX_SHADOW_STEPS)
    owner = np.repeat(np.arange(centres.shape[0]), steps + 1)
    first = np.repeat(np.cumsum(steps + 1) - (steps + 1), steps + 1)
    frac = (np.arange(owner.size) - first) / np.maximum(steps[owner], 1)
    swept = centres[owner] - sun[None, :] * (frac * length[owner])[:, None]
    return swept, radii[owner], owner


def cull_view(
    model: CameraModel,
    t_map_cam: F64,
    actors: Actors,
    t_s: float,
    sun: F64 | None,
) -> AgentCull:
    """The culls of one camera frame (``sun`` None: no shadows to care about)."""
    centres, radii = actors.bounding_spheres(t_s)
    pixels, seen = sphere_pixels(model, t_map_cam, centres, radii)
    if sun is None:
        return AgentCull(pixels, np.zeros_like(pixels), seen)
    sc, sr, owner = shadow_spheres(centres, radii, sun)
    shadow_pixels, seen_sh = sphere_pixels(model, t_map_cam, sc, sr)
    agents = seen.copy()
    agents[owner[seen_sh]] = True
    return AgentCull(pixels, shadow_pixels, agents)


def merge_culls(culls: list[AgentCull]) -> AgentCull:
    """The culls of cameras rendered together: their pixels one camera after the other, and
    every agent any of them may see or see the shadow of."""
    return AgentCull(
        np.concatenate([c.pixels for c in culls]),
        np.concatenate([c.shadow_pixels for c in culls]),
        np.logical_or.reduce([c.agents for c in culls]),
    )
