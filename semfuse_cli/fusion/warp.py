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
848x480), too slow through the full lens model (44 ms). The lens model is tabulated
once instead, at one-pixel spacing over the normalized image plane, with
:meth:`CameraModel.project` itself, and looked up bilinearly with ``cv2.remap``; the
error against the exact model is below 0.025 px (cv2.remap's 1/32-cell position
quantization; tested). Cameras without distortion use
``K`` directly.

The previous frame's scores are warped as images of four class channels
(:func:`pack_rows`, :func:`warp_packed`): OpenCV 5 interpolates 1-4 channel float images
with float maps exactly and about as fast per pixel as one channel, while a 15-channel
image goes through its 1/32-pixel fixed-point path (up to 0.02 in score on noisy inputs).
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
from numpy.typing import NDArray

from semfuse_cli.fusion.errors import FusionInputError
from semfuse_cli.geometry import CameraModel, invert_transform

F32 = NDArray[np.float32]
Mask = NDArray[np.bool_]
# Map value of unmatched pixels: far outside any image, so cv2.remap never reads there.
OUTSIDE = np.float32(-1.0e5)
# Depth given to pixels without depth when they are warped "at infinity".
_FAR_M = 1.0e6
_MAX_TABLE = 4096


def clean_depth(depth: NDArray[np.floating], min_depth_m: float) -> F32:
    """``(H, W) float32`` depth with NaN wherever it is missing (NaN, inf, below the minimum)."""
    z = np.asarray(depth, dtype=np.float32)
    return np.where(np.isfinite(z) & (z >= min_depth_m), z, np.float32(np.nan)).astype(np.float32)


@dataclass(frozen=True, slots=True, eq=False)
class Correspondence:
    """Previous-frame positions of the current pixels.

    Attributes:
        map_x, map_y: ``(H, W) float32`` pixel positions in the previous image, clamped to
            the grid of pixel centres; :data:`OUTSIDE` where unmatched.
        valid: ``(H, W) bool`` matched pixels (in view then, depth consistent).
    """

    map_x: F32
    map_y: F32
    valid: Mask


class _LensTable:
    """Normalized image-plane coordinates ``(x/z, y/z)`` to pixels, tabulated."""

    def __init__(self, camera: CameraModel) -> None:
        w, h = camera.width, camera.height
        us = np.linspace(-0.5, w - 0.5, 2 * w)
        vs = np.linspace(-0.5, h - 0.5, 2 * h)
        border = np.concatenate(
            [
                np.column_stack([us, np.full_like(us, -0.5)]),
                np.column_stack([us, np.full_like(us, h - 0.5)]),
                np.column_stack([np.full_like(vs, -0.5), vs]),
                np.column_stack([np.full_like(vs, w - 0.5), vs]),
            ]
        )
        rays = camera.unproject(border)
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
        self.table = uv.reshape(ny, nx, 2).astype(np.float32)

    def lookup(self, x: F32, y: F32) -> tuple[F32, F32]:
        # NaN and inf positions read the border value in cv2.remap: no cleaning needed.
        mx = (x - np.float32(self.origin[0])) * np.float32(1.0 / self.step)
        my = (y - np.float32(self.origin[1])) * np.float32(1.0 / self.step)
        uv = cv2.remap(
            self.table,
            mx,
            my,
            cv2.INTER_LINEAR,
            borderMode=cv2.BORDER_CONSTANT,
            borderValue=(float(OUTSIDE), float(OUTSIDE), 0.0, 0.0),
        )
        return np.ascontiguousarray(uv[:, :, 0]), np.ascontiguousarray(uv[:, :, 1])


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
        self._ray_planes = tuple(np.ascontiguousarray(self.rays[:, :, i]) for i in range(3))
        self._outside = np.full((h, w), OUTSIDE, dtype=np.float32)
        self._linear = camera.distortion.model == "none" and np.array_equal(
            camera.rotation, np.eye(3)
        )
        self._table = None if self._linear else _LensTable(camera)

    @property
    def shape(self) -> tuple[int, int]:
        return self.camera.height, self.camera.width

    def project_normalized(self, x: F32, y: F32, z: F32) -> tuple[F32, F32]:
        """Pixels of camera-frame points given as ``x, y, z`` planes (``(H, W)`` each)."""
        with np.errstate(divide="ignore", invalid="ignore"):
            xn = np.asarray(cv2.divide(x, z), dtype=np.float32)
            yn = np.asarray(cv2.divide(y, z), dtype=np.float32)
        if self._linear:
            k = self.camera.k
            u = xn * np.float32(k[0, 0]) + yn * np.float32(k[0, 1]) + np.float32(k[0, 2])
            v = yn * np.float32(k[1, 1]) + np.float32(k[1, 2])
            return u.astype(np.float32), v.astype(np.float32)
        if self._table is not None and self._table.ok:
            return self._table.lookup(xn, yn)
        pts = np.stack([x, y, z], axis=-1).reshape(-1, 3)
        exact, _ = self.camera.project(pts)
        uv = exact.astype(np.float32).reshape(*x.shape, 2)
        return np.ascontiguousarray(uv[:, :, 0]), np.ascontiguousarray(uv[:, :, 1])

    def correspondence(
        self, depth: F32, t_prev_cur: NDArray[np.float64], prev_depth: F32
    ) -> Correspondence:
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
        # X_prev = z * (R ray) + t: rotate the unit-depth rays once, then per-plane OpenCV
        # calls (no depth: far away); numpy broadcasting over (H, W, 3) is 5x slower.
        z = cv2.patchNaNs(depth.copy(), _FAR_M)
        rx, ry, rz = self._ray_planes
        x, y, zp = (
            np.asarray(cv2.scaleAdd(rz, r[2], cv2.addWeighted(rx, r[0], ry, r[1], 0.0)), np.float32)
            for r in np.asarray(t_prev_cur[:3, :3], dtype=np.float64).tolist()
        )
        for i, plane in enumerate((x, y, zp)):
            cv2.multiply(plane, z, dst=plane)
            cv2.add(plane, float(t_prev_cur[i, 3]), dst=plane)
        uv = self._to_pixels(x, y, zp)
        bound = (np.nextafter(np.float32(w - 0.5), 0), np.nextafter(np.float32(h - 0.5), 0))
        inside = cv2.inRange(uv, (-0.5, -0.5, 0.0, 0.0), (float(bound[0]), float(bound[1]), 0, 0))
        cv2.bitwise_and(inside, cv2.compare(zp, self.min_depth_m, cv2.CMP_GE), dst=inside)  # type: ignore[call-overload]
        # Positions outside the image (or NaN) read NaN: "no depth then".
        then = cv2.remap(
            prev_depth,
            uv,
            None,
            cv2.INTER_NEAREST,
            borderMode=cv2.BORDER_CONSTANT,
            borderValue=float("nan"),
        )
        # |z_prev - then| <= m + rel * then; NaN on either side (no depth now: z_prev is far
        # away; none then: NaN) compares false.
        limit = np.asarray(cv2.multiply(then, self.tolerance_rel), dtype=np.float32)
        cv2.add(limit, self.tolerance_m, dst=limit)
        matched = cv2.compare(cv2.absdiff(zp, then), limit, cv2.CMP_LE)
        if self.at_infinity:
            none_now = cv2.compare(depth, depth, cv2.CMP_NE)  # NaN
            none_then = cv2.compare(then, then, cv2.CMP_NE)
            cv2.bitwise_or(matched, cv2.bitwise_and(none_now, none_then), dst=matched)
        cv2.bitwise_and(matched, inside, dst=matched)
        valid = matched > 0
        cv2.max(uv, (0.0, 0.0, 0.0, 0.0), dst=uv)
        cv2.min(uv, (float(w - 1), float(h - 1), 0.0, 0.0), dst=uv)
        map_x, map_y = (np.asarray(m, dtype=np.float32) for m in cv2.split(uv))
        unmatched = cv2.bitwise_not(matched)
        for m in (map_x, map_y):
            cv2.copyTo(self._outside, unmatched, m)
        return Correspondence(map_x, map_y, valid)

    def _to_pixels(self, x: F32, y: F32, z: F32) -> F32:
        """``(H, W, 2)`` pixels of camera-frame points given as ``x, y, z`` planes."""
        if self._linear:
            k = self.camera.k
            with np.errstate(divide="ignore", invalid="ignore"):
                u = cv2.divide(x, z, scale=float(k[0, 0]))
                v = cv2.divide(y, z, scale=float(k[1, 1]))
            if k[0, 1] != 0.0:
                cv2.scaleAdd(v, float(k[0, 1] / k[1, 1]), u, dst=u)
            cv2.add(u, float(k[0, 2]), dst=u)
            cv2.add(v, float(k[1, 2]), dst=v)
            return np.asarray(cv2.merge([u, v]), dtype=np.float32)
        table = self._table
        if table is not None and table.ok:
            # Normalized coordinates straight to table cells: (x / z - origin) / step.
            s = 1.0 / table.step
            cx = cv2.add(cv2.divide(x, z, scale=s), float(-table.origin[0] * s))
            cy = cv2.add(cv2.divide(y, z, scale=s), float(-table.origin[1] * s))
            uv = cv2.remap(
                table.table,
                cx,
                cy,
                cv2.INTER_LINEAR,
                borderMode=cv2.BORDER_CONSTANT,
                borderValue=(float(OUTSIDE), float(OUTSIDE), 0.0, 0.0),
            )
            return np.asarray(uv, dtype=np.float32)
        u, v = self.project_normalized(x, y, z)
        return np.asarray(cv2.merge([u, v]), dtype=np.float32)

    @staticmethod
    def warp(values: F32, corr: Correspondence, base: F32, rows: slice | None = None) -> F32:
        """``values`` of the previous frame at the current pixels; ``base`` where unmatched.

        ``values`` and ``base`` are ``(H, W)`` or ``(H, W, C)`` float32; bilinear. With
        ``rows``, only that band of current rows is produced (``(rows, W[, C])``).
        """
        band = slice(None) if rows is None else rows
        src = np.ascontiguousarray(values, dtype=np.float32)
        map_x, map_y, valid = corr.map_x[band], corr.map_y[band], corr.valid[band]
        out = np.asarray(
            cv2.remap(src, map_x, map_y, cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT),
            dtype=np.float32,
        ).reshape(valid.shape + src.shape[2:])
        # Unmatched pixels are usually few: copying just them beats copying the whole base.
        miss = np.flatnonzero(~valid)
        if miss.size:
            flat = np.asarray(base, dtype=np.float32)[band].reshape(valid.size, -1)
            out.reshape(valid.size, -1)[miss] = flat[miss]
        return out


def _groups(c: int) -> list[range]:
    """Classes ``0..C-1`` in groups of up to four (one multi-channel image each)."""
    return [range(g, min(g + 4, c)) for g in range(0, c, 4)]


def packed_like(c: int, h: int, w: int) -> list[F32]:
    """Empty packed images for ``C`` classes of ``H x W`` (see :func:`pack_rows`)."""
    return [np.empty((h, w, len(g)) if len(g) > 1 else (h, w), np.float32) for g in _groups(c)]


def pack_rows(planes: F32, packed: list[F32], rows: slice) -> None:
    """Write ``(C, rows, W)`` class planes into ``rows`` of the packed images.

    Class ``k`` goes to channel ``k % 4`` of image ``k // 4``: :func:`warp_packed` then
    remaps four classes per OpenCV call.
    """
    for image, group in zip(packed, _groups(planes.shape[0]), strict=True):
        if len(group) == 1:
            image[rows] = planes[group.start]
        else:
            cv2.merge([planes[k] for k in group], dst=image[rows])


def warp_packed(quads: list[F32], corr: Correspondence, rows: slice, out: F32) -> None:
    """The packed previous planes at the current pixels of ``rows``, into ``(C, m)`` ``out``.

    Bilinear, 0 where unmatched. OpenCV remaps a 4-channel float image about as fast as a
    1-channel one, so four packed images cost about a third of 15 plane remaps.
    """
    map_x, map_y = corr.map_x[rows], corr.map_y[rows]
    shape = map_x.shape
    c = out.shape[0]
    for image, group in zip(quads, _groups(c), strict=True):
        warped = cv2.remap(image, map_x, map_y, cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT)
        if len(group) == 1:
            out[group.start] = warped.reshape(-1)
        else:
            cv2.split(warped, [out[k].reshape(shape) for k in group])


def relative_pose(
    t_world_prev: NDArray[np.float64], t_world_cur: NDArray[np.float64]
) -> NDArray[np.float64]:
    """``T_prev_cur = inv(T_world_prev) @ T_world_cur``: the current camera in the previous one."""
    out: NDArray[np.float64] = invert_transform(t_world_prev) @ t_world_cur
    return out
