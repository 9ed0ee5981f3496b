"""Closed 2-D paths parameterized by arc length (routes of the platform and the agents)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from semfuse_cli._arrays import F64


@dataclass(frozen=True, slots=True, eq=False)
class PathLoop:
    """A closed polyline ``points (P, 2)`` (the last point connects back to the first).

    Positions are linear between the points. The heading is each segment's own except
    near its ends, where it blends linearly into the next one, so it is continuous and its
    rate (the curvature) is piecewise constant — smooth enough for a vehicle's yaw.
    """

    points: F64
    cumlen: F64  # (P + 1,) arc length at each point, the first point repeated at the end
    mid_s: F64  # (2 P + 2,) arc length of the heading knots, wrapped at both ends
    mid_heading: F64  # (2 P + 2,) unwrapped heading at those knots

    @staticmethod
    def from_points(points: ArrayLike) -> PathLoop:
        pts = np.asarray(points, np.float64).reshape(-1, 2)
        closed = np.concatenate([pts, pts[:1]])
        seg = np.diff(closed, axis=0)
        seglen = np.hypot(seg[:, 0], seg[:, 1])
        if np.any(seglen <= 0):
            keep = seglen > 0
            return PathLoop.from_points(pts[keep])
        cumlen = np.concatenate([[0.0], np.cumsum(seglen)])
        heading = np.unwrap(np.arctan2(seg[:, 1], seg[:, 0]))
        total = cumlen[-1]
        # total turning over one lap (+-2 pi for a simple loop), so the heading continues
        # smoothly from the closing segment into the first one
        step = np.angle(np.exp(1j * (heading[0] - heading[-1])))
        full = heading[-1] + step - heading[0]
        # Each segment keeps its exact heading except within a blend zone at both ends,
        # half as long as the shortest neighbouring segment.
        blend = 0.5 * np.minimum(seglen, np.minimum(np.roll(seglen, 1), np.roll(seglen, -1)))
        knot_s = np.stack([cumlen[:-1] + blend, cumlen[1:] - blend], 1).ravel()
        knot_h = np.repeat(heading, 2)
        mid_s = np.concatenate([[knot_s[-1] - total], knot_s, [knot_s[0] + total]])
        mid_h = np.concatenate([[knot_h[-1] - full], knot_h, [knot_h[0] + full]])
        return PathLoop(pts, cumlen, mid_s, mid_h)

    @property
    def length(self) -> float:
        return float(self.cumlen[-1])

    def position(self, s: ArrayLike) -> F64:
        """``(N, 2)`` positions at arc lengths ``s`` (wrapped into the loop)."""
        sw = np.mod(np.asarray(s, np.float64), self.length)
        closed = np.concatenate([self.points, self.points[:1]])
        return np.stack(
            [np.interp(sw, self.cumlen, closed[:, 0]), np.interp(sw, self.cumlen, closed[:, 1])], -1
        )

    def heading(self, s: ArrayLike) -> F64:
        """Heading (radians, from +x counter-clockwise) at arc lengths ``s``."""
        sw = np.mod(np.asarray(s, np.float64), self.length)
        return np.interp(sw, self.mid_s, self.mid_heading)

    def curvature(self, s: ArrayLike) -> F64:
        """d heading / d s (1/m), positive for left turns."""
        sw = np.mod(np.asarray(s, np.float64), self.length)
        with np.errstate(divide="ignore", invalid="ignore"):
            k = np.nan_to_num(np.diff(self.mid_heading) / np.diff(self.mid_s))
        idx = np.clip(np.searchsorted(self.mid_s, sw, side="right") - 1, 0, k.size - 1)
        return np.asarray(k[idx], np.float64)

    def project(self, xy: ArrayLike) -> F64:
        """Arc length of the point of the loop nearest to each of ``xy (N, 2)``."""
        q = np.asarray(xy, np.float64).reshape(-1, 2)
        closed = np.concatenate([self.points, self.points[:1]])
        a, b = closed[:-1], closed[1:]
        ab = b - a
        seglen2 = np.maximum(np.einsum("ij,ij->i", ab, ab), 1e-12)
        t = np.clip(np.einsum("nij,ij->ni", q[:, None, :] - a[None], ab) / seglen2, 0.0, 1.0)
        foot = a[None] + t[..., None] * ab[None]
        d2 = np.sum((foot - q[:, None, :]) ** 2, axis=-1)
        best = np.argmin(d2, axis=1)
        rows = np.arange(q.shape[0])
        return np.asarray(self.cumlen[best] + t[rows, best] * np.sqrt(seglen2[best]), np.float64)


def rounded_rect(
    x0: float,
    y0: float,
    x1: float,
    y1: float,
    radius: float,
    *,
    clockwise: bool = False,
    step_deg: float = 5.0,
) -> PathLoop:
    """The rectangle ``[x0, x1] x [y0, y1]`` with corner arcs of ``radius``, from the middle
    of its bottom edge."""
    r = float(min(radius, (x1 - x0) / 2.0, (y1 - y0) / 2.0))
    n = max(2, int(np.ceil(90.0 / step_deg)) + 1)
    pts: list[F64] = [np.array([[(x0 + x1) / 2.0, y0]])]
    corners = [
        ((x1 - r, y0 + r), -90.0),
        ((x1 - r, y1 - r), 0.0),
        ((x0 + r, y1 - r), 90.0),
        ((x0 + r, y0 + r), 180.0),
    ]
    for (cx, cy), a0 in corners:
        if r > 0:
            a = np.radians(a0 + np.linspace(0.0, 90.0, n))
            pts.append(np.stack([cx + r * np.cos(a), cy + r * np.sin(a)], 1))
        else:
            corner = {-90.0: (x1, y0), 0.0: (x1, y1), 90.0: (x0, y1), 180.0: (x0, y0)}[a0]
            pts.append(np.array([corner]))
    out = np.concatenate(pts)
    if clockwise:
        out = np.concatenate([out[:1], out[1:][::-1]])
    return PathLoop.from_points(out)
