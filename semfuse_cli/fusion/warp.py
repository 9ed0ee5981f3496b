"""Where each pixel of the current frame was in the previous one (for Eq. 4).

A backward warp: every current pixel is lifted to 3-D with the *current* depth, moved by
the relative camera pose ``T_prev_cur`` and projected into the previous image. Unlike a
forward splat it leaves no holes and needs no z-buffer, and it tells disocclusions apart
directly: a pixel is only matched when its predicted depth in the previous frame agrees
with the previous depth image there. Where the previous frame saw something nearer (the
point was hidden then, or a person stood there) or farther (a person has walked into the
pixel), the pixel has no previous value and takes the current scores alone; so a moving
person leaves no ghost trail.

Pixels without depth (sky, beyond the sensor's range) are warped as points at infinity,
by the rotation alone, and matched only where the previous frame had no depth either.

The projection into the previous frame runs per pixel each frame (407k pixels at
848x480); through the full lens model it would cost several times the rest of the warp.
The lens model is tabulated once instead, at one-pixel spacing over the normalized image
plane, with :meth:`CameraModel.project` itself, and looked up bilinearly with
``cv2.remap`` (four float channels, which OpenCV interpolates exactly); the error against
the exact model is below 0.001 px (tested). Cameras without distortion use ``K`` directly.

The previous frame's scores are sampled at the nearest previous pixel (by the image
fusion's kernel, :mod:`._kernels`): the one whose depth the match was tested against, so a
pixel at a depth edge never mixes the foreground's and the background's scores
(``docs/fusion.md``: nearest against bilinear, measured).
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from semfuse_cli._arrays import F32, F64, Bool, Floats
from semfuse_cli.fusion._kernels import OUTSIDE, match_depths
from semfuse_cli.fusion.errors import FusionInputError
from semfuse_cli.fusion.visibility import border_rays
from semfuse_cli.geometry import CameraModel, invert_transform

# Depth given to pixels without depth when they are warped "at infinity".
_FAR_M = 1.0e6
_MAX_TABLE = 4096


def clean_depth(depth: Floats, min_depth_m: float) -> F32:
    """``(H, W) float32`` depth with NaN wherever it is missing (NaN, inf, below the minimum)."""
    z = np.ascontiguousarray(depth, dtype=np.float32)
    if z.ndim != 2:
        return np.where(np.isfinite(z) & (z >= min_depth_m), z, np.float32(np.nan)).astype(
            np.float32
        )
    # One OpenCV range test (NaN and inf fall outside) and a masked copy: 3x numpy's speed.
    keep = cv2.inRange(z, float(min_depth_m), float(np.finfo(np.float32).max))
    out = np.full(z.shape, np.nan, dtype=np.float32)
    cv2.copyTo(z, keep, out)
    return out


@dataclass(frozen=True, slots=True, eq=False)
class Correspondence:
    """Previous-frame positions of the current pixels.

    Attributes:
        map_x, map_y: ``(H, W) float32`` pixel positions in the previous image, each less
            than half a pixel outside the grid of pixel centres (so it rounds to a pixel);
            :data:`OUTSIDE` where unmatched.
        valid: ``(H, W) bool`` matched pixels (in view then, depth consistent).
    """

    map_x: F32
    map_y: F32
    valid: Bool


class _Scratch:
    """float32 work arrays of given shapes, kept between calls while the shapes stay (a
    camera's frames in turn): fresh 1.6 MB planes per frame cost page faults on every
    frame. Not thread-safe: one owner per thread."""

    def __init__(self) -> None:
        self._arrays: tuple[F32, ...] = ()

    def get(self, *shapes: tuple[int, ...]) -> tuple[F32, ...]:
        if tuple(a.shape for a in self._arrays) != shapes:
            self._arrays = tuple(np.empty(shape, dtype=np.float32) for shape in shapes)
        return self._arrays


class _LensTable:
    """Normalized image-plane coordinates ``(x/z, y/z)`` to pixels, tabulated."""

    def __init__(self, camera: CameraModel) -> None:
        self._scratch = _Scratch()
        rays = border_rays(camera)
        self.ok = bool(np.all(np.isfinite(rays)) and np.all(rays[:, 2] > 1e-6))
        if not self.ok:
            return
        xy = rays[:, :2] / rays[:, 2:3]
        lo, hi = xy.min(axis=0), xy.max(axis=0)
        pad = 0.02 * (hi - lo)
        step = 1.0 / max(camera.fx, camera.fy)
        step = max(step, float(np.max((hi - lo + 2 * pad) / (_MAX_TABLE - 3))))
        self.origin = lo - pad - 2 * step
        self.step = step
        nx, ny = (np.ceil((hi + pad + 2 * step - self.origin) / step).astype(int) + 1).tolist()
        gx = self.origin[0] + step * np.arange(nx)
        gy = self.origin[1] + step * np.arange(ny)
        grid = np.stack(np.meshgrid(gx, gy), axis=-1).reshape(-1, 2)
        uv, _ = camera.project(np.column_stack([grid, np.ones(grid.shape[0])]))
        # (u, v, 0, 0): cv2.remap interpolates four float channels 3x faster than two.
        self.table = np.zeros((ny, nx, 4), dtype=np.float32)
        self.table[:, :, :2] = uv.reshape(ny, nx, 2)
        # The pixel rectangle inside the images of the table's edges (one cell in): every
        # point that projects into it lies on the table, so no position there is OUTSIDE.
        inner = self.table[1:-1, 1:-1]
        self.cover = (
            float(inner[:, 0, 0].max()),
            float(inner[0, :, 1].max()),
            float(inner[:, -1, 0].min()),
            float(inner[-1, :, 1].min()),
        )

    @property
    def to_cells(self) -> F64:
        """``(3, 3)`` normalized coordinates ``(x, y, 1)`` to homogeneous table cells."""
        s = 1.0 / self.step
        return np.array([[s, 0.0, -self.origin[0] * s], [0.0, s, -self.origin[1] * s], [0, 0, 1]])

    def lookup_cells(self, cx: F32, cy: F32) -> tuple[F32, F32]:
        """Pixels ``u, v`` at table cells ``cx, cy`` (``(h, w)`` planes each); NaN and
        cells off the table read :data:`OUTSIDE`."""
        shape = cx.shape
        uv, rest_a, rest_b = self._scratch.get((*shape, 4), shape, shape)
        cv2.remap(
            self.table,
            cx,
            cy,
            cv2.INTER_LINEAR,
            dst=uv,
            borderMode=cv2.BORDER_CONSTANT,
            borderValue=(float(OUTSIDE), float(OUTSIDE), 0.0, 0.0),
        )
        # The interleaved result and the two unused channels are scratch kept between
        # calls; splitting all four channels costs what extracting one does.
        u, v = np.empty(shape, dtype=np.float32), np.empty(shape, dtype=np.float32)
        cv2.split(uv, [u, v, rest_a, rest_b])
        return u, v

    def lookup(self, x: F32, y: F32) -> tuple[F32, F32]:
        """Pixels of normalized coordinates given as ``(H, W)`` planes."""
        s = np.float32(1.0 / self.step)
        cx = ((x - np.float32(self.origin[0])) * s).astype(np.float32)
        cy = ((y - np.float32(self.origin[1])) * s).astype(np.float32)
        return self.lookup_cells(cx, cy)


class RayProjector:
    """Pixels in ``camera`` of points given as a ray and a depth per source pixel.

    The source point of a pixel with depth ``z`` and unit-depth ray ``r`` is ``z r``; in
    ``camera`` it is ``X = R (z r) + t``. The projection only needs ``X / z = R r + t / z``,
    a linear function of ``(x, y, 1, 1 / z)`` for ``r = (x, y, 1) r_z``, up to the
    positive scale ``r_z`` (1 for cameras without rectification): so each homogeneous
    coordinate of ``P [R | t] (x, y, 1, 1 / z)`` is two OpenCV calls on ``(h, w)`` planes,
    where ``P`` maps normalized coordinates to pixels (``K``, no distortion) or to
    lens-table cells (:class:`_LensTable`). A camera whose lens cannot be tabulated goes
    through :meth:`CameraModel.project` per point.

    A projector keeps scratch planes between calls: use one per thread (an
    :class:`~.image.ImageFuser` owns its own).
    """

    def __init__(self, rays: F32, camera: CameraModel) -> None:
        """``rays``: ``(h, w, 3)`` unit-depth rays of any grid of source pixels."""
        self.camera = camera
        self._scratch = _Scratch()
        ray_z = rays[:, :, 2]
        self._ray_z = None if np.all(ray_z == 1.0) else np.ascontiguousarray(ray_z)
        with np.errstate(divide="ignore", invalid="ignore"):
            self._x, self._y = (
                np.ascontiguousarray(rays[:, :, i] / ray_z, dtype=np.float32) for i in (0, 1)
            )
        linear = camera.distortion.model == "none" and np.array_equal(camera.rotation, np.eye(3))
        self.table = None if linear else _LensTable(camera)
        if linear:
            self._to_image: F64 | None = np.asarray(camera.k, dtype=np.float64)
        elif self.table is not None and self.table.ok:
            self._to_image = self.table.to_cells
        else:
            self._to_image = None  # the exact lens model per point (slow)

    def project(self, depth: F32, t_camera_source: F64) -> tuple[F32, F32, F32]:
        """Positions ``u, v`` and depths in ``camera``, ``(h, w)`` planes each.

        ``depth``: ``(h, w)`` float32 source depths; NaN counts as far away (``_FAR_M``:
        in effect the rotation alone). Positions beyond the lens table are
        :data:`OUTSIDE`; behind the camera, anything (their depth is negative).
        """
        # Scratch for the cell planes only where they are looked up in a table; otherwise
        # they are the result, which the caller keeps (and the depth test writes into).
        tabled = self.table is not None and self._to_image is not None
        planes = self._scratch.get(*[depth.shape] * (7 if tabled else 5))
        z, inverse, hx, hy, hz = planes[:5]
        np.copyto(z, depth)
        cv2.patchNaNs(z, _FAR_M)
        cv2.divide(1.0, z, dst=inverse)
        if self._ray_z is not None:
            cv2.divide(inverse, self._ray_z, dst=inverse)
        to_image = np.eye(3) if self._to_image is None else self._to_image
        a = (to_image @ np.asarray(t_camera_source, dtype=np.float64)[:3, :]).tolist()
        for h, r in zip((hx, hy, hz), a, strict=True):
            cv2.addWeighted(self._x, r[0], self._y, r[1], r[2], dst=h)
            cv2.scaleAdd(inverse, r[3], h, dst=h)
        # X's z is the third homogeneous coordinate times z (times r_z).
        z_out = np.asarray(cv2.multiply(hz, z), dtype=np.float32)
        if self._ray_z is not None:
            cv2.multiply(z_out, self._ray_z, dst=z_out)
        if self._to_image is None:
            scale = z if self._ray_z is None else z * self._ray_z
            points = np.stack([hx * scale, hy * scale, hz * scale], axis=-1)  # X itself
            exact, _ = self.camera.project(points.reshape(-1, 3))
            uv = exact.astype(np.float32).reshape(*z.shape, 2)
            return np.ascontiguousarray(uv[:, :, 0]), np.ascontiguousarray(uv[:, :, 1]), z_out
        cell_u, cell_v = planes[5:] if tabled else (np.empty_like(hx), np.empty_like(hy))
        with np.errstate(divide="ignore", invalid="ignore"):
            cv2.divide(hx, hz, dst=cell_u)
            cv2.divide(hy, hz, dst=cell_v)
        if self.table is not None:
            return (*self.table.lookup_cells(cell_u, cell_v), z_out)
        return cell_u, cell_v, z_out


class PixelWarper:
    """Backward warp of one camera's images between consecutive frames (module docstring)."""

    def __init__(
        self,
        camera: CameraModel,
        *,
        tolerance_m: float = 0.2,
        tolerance_rel: float = 0.05,
        min_depth_m: float = 0.1,
        missing_depth_at_infinity: bool = True,
    ) -> None:
        """Precompute the viewing ray of every pixel and the lens table.

        Raises:
            FusionInputError: a camera whose projection centre is offset (the second camera
                of a rectified stereo pair); warp with the first camera's images instead.
        """
        if np.any(camera.offset != 0.0):
            raise FusionInputError(
                f"camera {camera.frame_id!r} has a projection-centre offset (a rectified "
                "stereo secondary); temporal warping needs a central camera."
            )
        self.camera = camera
        self.tolerance_m = float(tolerance_m)
        self.tolerance_rel = float(tolerance_rel)
        self.min_depth_m = float(min_depth_m)
        self.at_infinity = bool(missing_depth_at_infinity)
        h, w = camera.height, camera.width
        v, u = np.mgrid[0:h, 0:w]
        pixels = np.column_stack([u.ravel(), v.ravel()]).astype(np.float64)
        # unproject_depth with z = 1: the camera-frame point at unit depth per pixel.
        self.rays = camera.unproject_depth(pixels, np.ones(h * w)).astype(np.float32)
        self.rays = self.rays.reshape(h, w, 3)
        self._projector = RayProjector(self.rays, camera)

    @property
    def shape(self) -> tuple[int, int]:
        return self.camera.height, self.camera.width

    def correspondence(self, depth: F32, t_prev_cur: F64, prev_depth: F32) -> Correspondence:
        """Match the current pixels to the previous frame.

        Args:
            depth: ``(H, W)`` current depth from :func:`clean_depth` (NaN missing).
            t_prev_cur: ``(4, 4)`` the current camera pose in the previous camera's frame,
                ``inv(T_world_prev) @ T_world_cur``.
            prev_depth: ``(H, W)`` the previous frame's cleaned depth.
        """
        h, w = self.shape
        if depth.shape != (h, w) or prev_depth.shape != (h, w):
            raise FusionInputError(
                f"depth images must be {w}x{h} like the camera; got {depth.shape[::-1]} and "
                f"{prev_depth.shape[::-1]}."
            )
        map_x, map_y, z_prev = self._projector.project(
            depth, np.asarray(t_prev_cur, dtype=np.float64)
        )
        # In the image, in front of the camera, and |z_prev - then| <= m + rel * then with
        # the previous depth at the nearest previous pixel ("then"); or no depth now nor
        # then (NaN), with ``at_infinity``. Unmatched positions become OUTSIDE.
        valid = np.empty((h, w), dtype=bool)
        match_depths(
            map_x,
            map_y,
            np.asarray(z_prev, dtype=np.float32),
            np.ascontiguousarray(depth, dtype=np.float32),  # no copy for clean_depth's
            np.ascontiguousarray(prev_depth, dtype=np.float32),
            self.tolerance_m,
            self.tolerance_rel,
            self.min_depth_m,
            self.at_infinity,
            valid,
        )
        return Correspondence(map_x, map_y, valid)


def relative_pose(t_world_prev: F64, t_world_cur: F64) -> F64:
    """``T_prev_cur = inv(T_world_prev) @ T_world_cur``: the current camera in the previous one."""
    out: F64 = invert_transform(t_world_prev) @ t_world_cur
    return out
