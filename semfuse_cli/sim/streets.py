"""Streets: road surface, lane markings, crosswalks, kerbs and sidewalks, street furniture
and parked vehicles along the kerbs."""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np

from semfuse_cli.sim import props
from semfuse_cli.sim.classes import class_ids
from semfuse_cli.sim.config import SceneConfig
from semfuse_cli.sim.layout import KERB_HEIGHT_M, Block, CityLayout
from semfuse_cli.sim.materials import material_id
from semfuse_cli.sim.mesh import MeshBuilder, box, quad, quads

ASPHALT = (0.085, 0.085, 0.09)
PAINT = (0.78, 0.78, 0.74)
CONCRETE = (0.40, 0.39, 0.37)
GRASS = (0.14, 0.27, 0.07)
MARGIN_M = 45.0


@dataclass(frozen=True, slots=True)
class Side:
    """One kerb side of a block: from ``a`` to ``b`` (clockwise around the block), the
    outward normal ``n`` (towards the road) and the unit direction ``u``."""

    block: Block
    a: tuple[float, float]
    b: tuple[float, float]
    n: tuple[float, float]

    @property
    def length(self) -> float:
        return float(np.hypot(self.b[0] - self.a[0], self.b[1] - self.a[1]))

    @property
    def u(self) -> tuple[float, float]:
        ln = self.length
        return ((self.b[0] - self.a[0]) / ln, (self.b[1] - self.a[1]) / ln)

    def point(self, along: float, out: float) -> tuple[float, float]:
        """The point ``along`` metres from ``a`` and ``out`` metres towards the road."""
        u = self.u
        return (
            self.a[0] + along * u[0] + out * self.n[0],
            self.a[1] + along * u[1] + out * self.n[1],
        )

    @property
    def yaw(self) -> float:
        """Heading of clockwise traffic in the lane next to this kerb."""
        return float(np.arctan2(self.u[1], self.u[0]))

    @property
    def outward_yaw(self) -> float:
        return float(np.arctan2(self.n[1], self.n[0]))


def sides(block: Block) -> Iterator[Side]:
    """The four kerb sides of a block, clockwise (the direction of traffic next to it)."""
    x0, y0, x1, y1 = block.x0, block.y0, block.x1, block.y1
    yield Side(block, (x0, y0), (x0, y1), (-1.0, 0.0))  # west, northwards
    yield Side(block, (x0, y1), (x1, y1), (0.0, 1.0))  # north, eastwards
    yield Side(block, (x1, y1), (x1, y0), (1.0, 0.0))  # east, southwards
    yield Side(block, (x1, y0), (x0, y0), (0.0, -1.0))  # south, westwards


def add_ground(b: MeshBuilder, layout: CityLayout) -> None:
    """Road surface over the whole city and terrain around it."""
    ids = class_ids()
    x0, y0, x1, y1 = layout.extent
    b.add(quad(x0, y0, x1, y1, 0.0), ids.road, material_id("asphalt"), ASPHALT)
    m, z = MARGIN_M, 0.05
    for rect in (
        (x0 - m, y0 - m, x1 + m, y0),
        (x0 - m, y1, x1 + m, y1 + m),
        (x0 - m, y0, x0, y1),
        (x1, y0, x1 + m, y1),
    ):
        b.add(quad(*rect, z), ids.terrain, material_id("grass"), GRASS)


def add_sidewalks(b: MeshBuilder, layout: CityLayout) -> None:
    """Every block stands on a kerb-high slab whose top is its sidewalk ring."""
    ids = class_ids()
    for blk in layout.blocks:
        slab = box(blk.width, blk.depth, KERB_HEIGHT_M, bottom=False)
        b.add(
            slab.moved(((blk.x0 + blk.x1) / 2, (blk.y0 + blk.y1) / 2, 0.0)),
            ids.sidewalk,
            material_id("concrete"),
            CONCRETE,
        )


def _road_sides(layout: CityLayout) -> Iterator[Side]:
    """Each road segment once: west and south sides of every block, plus the east and
    north sides of the last column and row."""
    for blk in layout.blocks:
        for k, side in enumerate(sides(blk)):
            if (
                k in (0, 3)
                or (k == 2 and blk.i == layout.nx - 1)
                or (k == 1 and blk.j == layout.ny - 1)
            ):
                yield side


def add_markings(b: MeshBuilder, layout: CityLayout, rng: np.random.Generator) -> None:
    """Dashed centre lines between intersections and zebra crossings at some of them."""
    ids = class_ids()
    road = layout.road_width
    corners: list[np.ndarray] = []
    for side in _road_sides(layout):
        ux, uy = side.u
        nx, ny = side.n
        c = np.arange(4.0, side.length - 4.0, 9.0)
        for along in c:
            p = np.array(side.point(along, road / 2.0))
            d = np.array([ux, uy]) * 1.5
            w = np.array([nx, ny]) * 0.075
            corners.append(np.array([p - d - w, p + d - w, p + d + w, p - d + w]))
        for end in (2.0, side.length - 5.0):
            if rng.random() < 0.5:
                continue
            for lat in np.arange(0.6, road - 0.5, 1.0):
                p0 = np.array(side.point(end, lat))
                d = np.array([ux, uy]) * 3.0
                w = np.array([nx, ny]) * 0.5
                corners.append(np.array([p0, p0 + d, p0 + d + w, p0 + w]))
    if corners:
        arr = np.asarray(corners)
        arr3 = np.concatenate([arr, np.full((*arr.shape[:2], 1), 0.01)], -1)
        b.add(quads(arr3), ids.road, material_id("road_paint"), PAINT)


def add_street_furniture(b: MeshBuilder, layout: CityLayout, rng: np.random.Generator) -> None:
    """Lamp posts, street trees, signs, traffic lights, benches and bins on the sidewalks."""
    z = KERB_HEIGHT_M
    sw = layout.sidewalk_width
    for blk in layout.blocks:
        for side in sides(blk):
            # sidewalk coordinates: out < 0 is on the block side of the kerb
            lamps = np.arange(12.0, side.length - 6.0, 25.0)
            for along in lamps:
                x, y = side.point(along, -0.45)
                props.add_object(b, props.street_lamp(), x, y, z, yaw=side.outward_yaw)
            if rng.random() < 0.5:
                for along in np.arange(6.0, side.length - 4.0, 12.5):
                    if np.min(np.abs(lamps - along)) < 3.0:
                        continue
                    x, y = side.point(along, -0.9)
                    props.add_object(b, props.tree(rng, scale=0.8), x, y, z)
            # a sign near the end of the side, facing traffic arriving at the corner
            x, y = side.point(side.length - 3.0, -0.5)
            yaw = side.yaw + np.pi
            if rng.random() < 0.7:
                props.add_object(b, props.traffic_sign(rng), x, y, z, yaw=yaw)
            elif rng.random() < 0.5:
                props.add_object(b, props.traffic_light(), x, y, z, yaw=yaw)
            for _ in range(int(rng.integers(0, 3))):
                along = rng.uniform(5.0, side.length - 5.0)
                x, y = side.point(along, -(sw - 0.35))
                obj = props.bench() if rng.random() < 0.5 else props.trash_bin()
                props.add_object(b, obj, x, y, z, yaw=side.yaw)


def add_parked_vehicles(
    b: MeshBuilder,
    layout: CityLayout,
    config: SceneConfig,
    rng: np.random.Generator,
    keep_free: list[tuple[float, float]],
) -> None:
    """Cars (and some trucks) in the parking strips; none within 4 m of ``keep_free``."""
    free = np.asarray(keep_free, np.float64).reshape(-1, 2)
    density = config.parked_per_100m / 100.0
    for blk in layout.blocks:
        for side in sides(blk):
            along = 7.0 + rng.exponential(1.0 / max(density, 1e-6)) if density > 0 else np.inf
            while along < side.length - 8.0:
                is_truck = rng.random() < config.truck_fraction
                pieces = (props.truck if is_truck else props.car)(rng, running=False)
                half = 4.5 if is_truck else 2.4
                x, y = side.point(along + half, layout.parking_offset + (0.2 if is_truck else 0.0))
                if free.size == 0 or np.min(np.hypot(free[:, 0] - x, free[:, 1] - y)) > 4.0 + half:
                    props.add_object(b, pieces, x, y, 0.0, yaw=side.yaw)
                along += 2 * half + 1.0 + rng.exponential(1.0 / density)


def add_roadworks(b: MeshBuilder, layout: CityLayout, rng: np.random.Generator) -> None:
    """A row of concrete barriers and cones in one parking strip."""
    blk = layout.blocks[int(rng.integers(len(layout.blocks)))]
    side = list(sides(blk))[int(rng.integers(4))]
    start = rng.uniform(8.0, max(9.0, side.length - 25.0))
    for k in range(int(rng.integers(3, 6))):
        x, y = side.point(start + 1.5 + 3.1 * k, layout.parking_offset)
        props.add_object(b, props.jersey_barrier(), x, y, 0.0, yaw=side.yaw)
    for k in range(3):
        x, y = side.point(start - 2.0 - 1.5 * k, layout.parking_offset)
        props.add_object(b, props.traffic_cone(), x, y, 0.0)


def add_margin_trees(b: MeshBuilder, layout: CityLayout, rng: np.random.Generator) -> None:
    """Trees scattered on the terrain around the city."""
    x0, y0, x1, y1 = layout.extent
    perimeter = 2 * (x1 - x0 + y1 - y0)
    for _ in range(int(perimeter / 12.0)):
        # a point in the margin ring, at least 3 m from the outer road
        while True:
            x = rng.uniform(x0 - MARGIN_M + 3, x1 + MARGIN_M - 3)
            y = rng.uniform(y0 - MARGIN_M + 3, y1 + MARGIN_M - 3)
            if not (x0 - 3 < x < x1 + 3 and y0 - 3 < y < y1 + 3):
                break
        props.add_object(b, props.tree(rng), x, y, 0.05, yaw=rng.uniform(0, 2 * np.pi))
