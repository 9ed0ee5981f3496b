"""The 2-D plan of the procedural city: a grid of blocks between roads, and the loops that
the platform and the agents follow.

The map frame is the city frame: ``x`` east, ``y`` north, ``z`` up, road surface at
``z = 0``, the south-west corner of the outer road at the origin. A block spans its kerb
line (sidewalk included); roads of ``road_width_m`` separate blocks and surround the grid.
Every road has two driving lanes with a parking strip at each kerb; traffic keeps right, so
a vehicle circling a block clockwise drives in the lane next to that block's parking strip.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np

from semfuse_cli.sim.config import PlatformConfig, SceneConfig
from semfuse_cli.sim.paths import PathLoop, rounded_rect

BlockKind = Literal["buildings", "park", "parking"]
KERB_HEIGHT_M = 0.15
PARKING_FRACTION = 0.175  # of the road width, at each kerb
LANE_FRACTION = 0.325


@dataclass(frozen=True, slots=True)
class Block:
    """One city block: grid index, kerb rectangle and what fills it."""

    i: int
    j: int
    x0: float
    y0: float
    x1: float
    y1: float
    kind: BlockKind

    @property
    def width(self) -> float:
        return self.x1 - self.x0

    @property
    def depth(self) -> float:
        return self.y1 - self.y0


@dataclass(frozen=True, slots=True, eq=False)
class CityLayout:
    """Blocks (row-major, ``blocks[j * nx + i]``), road geometry and the city extent."""

    blocks: tuple[Block, ...]
    nx: int
    ny: int
    road_width: float
    sidewalk_width: float
    extent: tuple[float, float, float, float]

    def block(self, i: int, j: int) -> Block:
        return self.blocks[j * self.nx + i]

    def group_rect(
        self, origin: tuple[int, int], size: tuple[int, int]
    ) -> tuple[float, float, float, float]:
        """Kerb rectangle enclosing the blocks ``origin .. origin + size - 1``."""
        lo = self.block(*origin)
        hi = self.block(origin[0] + size[0] - 1, origin[1] + size[1] - 1)
        return lo.x0, lo.y0, hi.x1, hi.y1

    @property
    def parking_offset(self) -> float:
        """Distance from the kerb to the middle of the parking strip."""
        return PARKING_FRACTION * self.road_width / 2.0

    @property
    def lane_offset(self) -> float:
        """Distance from the kerb to the middle of the lane next to it."""
        return (PARKING_FRACTION + LANE_FRACTION / 2.0) * self.road_width

    @property
    def bike_offset(self) -> float:
        """Where cyclists ride: just outside the parking strip."""
        return PARKING_FRACTION * self.road_width + 0.45


def _kinds(nx: int, ny: int, rng: np.random.Generator) -> list[BlockKind]:
    names: tuple[BlockKind, ...] = ("buildings", "park", "parking")
    draws = rng.choice(3, size=nx * ny, p=[0.65, 0.2, 0.15])
    kinds = [names[int(k)] for k in draws]
    if nx * ny >= 4:
        # every larger city has at least one park and one car park
        order = rng.permutation(nx * ny)
        kinds[int(order[0])] = "park"
        kinds[int(order[1])] = "parking"
        kinds[int(order[2])] = "buildings"
        kinds[int(order[3])] = "buildings"
    return kinds


def plan_city(config: SceneConfig, rng: np.random.Generator) -> CityLayout:
    """Block sizes and kinds drawn from ``rng``."""
    nx, ny = config.blocks
    lo, hi = config.block_size_m
    widths = rng.uniform(lo, hi, nx)
    depths = rng.uniform(lo, hi, ny)
    road = config.road_width_m
    xs = road + np.concatenate([[0.0], np.cumsum(widths + road)])
    ys = road + np.concatenate([[0.0], np.cumsum(depths + road)])
    kinds = _kinds(nx, ny, rng)
    blocks = tuple(
        Block(
            i,
            j,
            float(xs[i]),
            float(ys[j]),
            float(xs[i] + widths[i]),
            float(ys[j] + depths[j]),
            kinds[j * nx + i],
        )
        for j in range(ny)
        for i in range(nx)
    )
    return CityLayout(
        blocks, nx, ny, road, config.sidewalk_width_m, (0.0, 0.0, float(xs[-1]), float(ys[-1]))
    )


def platform_loop(layout: CityLayout, platform: PlatformConfig) -> PathLoop:
    """The platform's route, clockwise around its block group.

    A UAV follows the road centre lines; a car drives the lane next to the group's kerb
    (right-hand traffic), with corners wide enough to clear the kerb.
    """
    x0, y0, x1, y1 = layout.group_rect(platform.route_origin_block, platform.loop_blocks)
    if platform.kind == "uav":
        d = layout.road_width / 2.0
        radius = d
    else:
        d = layout.lane_offset
        radius = d + 2.5
    return rounded_rect(x0 - d, y0 - d, x1 + d, y1 + d, radius, clockwise=True)


def lane_loop(block: Block, layout: CityLayout, offset: float) -> PathLoop:
    """Clockwise loop ``offset`` metres outside the kerb of ``block`` (traffic keeps right)."""
    return rounded_rect(
        block.x0 - offset,
        block.y0 - offset,
        block.x1 + offset,
        block.y1 + offset,
        offset + 2.5,
        clockwise=True,
    )


def sidewalk_loop(block: Block, inset: float, *, clockwise: bool) -> PathLoop:
    """Loop ``inset`` metres inside the kerb of ``block`` (on its sidewalk)."""
    return rounded_rect(
        block.x0 + inset,
        block.y0 + inset,
        block.x1 - inset,
        block.y1 - inset,
        1.5,
        clockwise=clockwise,
    )
