"""What fills a block inside its sidewalk: buildings with yards, a park with a pond, or a
car park."""

from __future__ import annotations

import itertools

import numpy as np

from semfuse_cli.sim import props
from semfuse_cli.sim.buildings import STYLES, Footprint, add_building
from semfuse_cli.sim.classes import class_ids
from semfuse_cli.sim.config import SceneConfig
from semfuse_cli.sim.layout import KERB_HEIGHT_M, Block, CityLayout
from semfuse_cli.sim.materials import material_id
from semfuse_cli.sim.mesh import MeshBuilder, Part, grid_shape, heightfield, merge, quad, quads
from semfuse_cli.sim.props import RGB
from semfuse_cli.sim.streets import ASPHALT, CONCRETE, GRASS, PAINT

GROUND_Z = KERB_HEIGHT_M + 0.01  # interior surfaces sit just above the sidewalk slab
#: An axis-aligned rectangle ``(x0, y0, x1, y1)`` on the ground, metres.
Rect = tuple[float, float, float, float]


def _interior(blk: Block, layout: CityLayout) -> Rect:
    s = layout.sidewalk_width
    return blk.x0 + s, blk.y0 + s, blk.x1 - s, blk.y1 - s


def _ground(b: MeshBuilder, area: Rect, class_id: int, material: str, color: RGB) -> Rect:
    """Cover ``area`` with one ground quad of a class and material; returns ``area``."""
    b.add(quad(*area, GROUND_Z), class_id, material_id(material), color)
    return area


def _far_from(x: float, y: float, rects: list[Rect], clearance: float) -> bool:
    return all(
        not (r[0] - clearance < x < r[2] + clearance and r[1] - clearance < y < r[3] + clearance)
        for r in rects
    )


def _scatter(
    rng: np.random.Generator,
    area: tuple[float, float, float, float],
    count: int,
    avoid: list[Rect],
    *,
    clearance: float,
    margin: float = 1.5,
) -> list[tuple[float, float]]:
    x0, y0, x1, y1 = area
    out: list[tuple[float, float]] = []
    for _ in range(count * 20):
        if len(out) == count or x1 - x0 < 2 * margin or y1 - y0 < 2 * margin:
            break
        x, y = rng.uniform(x0 + margin, x1 - margin), rng.uniform(y0 + margin, y1 - margin)
        spaced = all(np.hypot(x - px, y - py) > clearance for px, py in out)
        if spaced and _far_from(x, y, avoid, clearance):
            out.append((x, y))
    return out


def _lots(rng: np.random.Generator, x0: float, y0: float, x1: float, y1: float) -> list[Rect]:
    """Split an interior into building lots: one or two rows along the long axis."""
    wide = (x1 - x0) >= (y1 - y0)
    length, depth = (x1 - x0, y1 - y0) if wide else (y1 - y0, x1 - x0)
    rows = 2 if depth > 28 else 1
    lots = []
    for r in range(rows):
        d0 = r * depth / rows
        d1 = (r + 1) * depth / rows
        n = int(rng.integers(1, 4)) if length > 30 else 1
        cuts = np.sort(rng.uniform(0.3, 0.7, n - 1)) if n > 1 else np.array([])
        edges = np.concatenate([[0.0], cuts * length, [length]])
        for a, b in itertools.pairwise(edges):
            lots.append(
                (x0 + a, y0 + d0, x0 + b, y0 + d1) if wide else (x0 + d0, y0 + a, x0 + d1, y0 + b)
            )
    return lots


def add_building_block(
    b: MeshBuilder, blk: Block, layout: CityLayout, config: SceneConfig, rng: np.random.Generator
) -> list[Rect]:
    """Buildings on lots, grass yards with trees and hedges, fences; returns footprints."""
    ids = class_ids()
    x0, y0, x1, y1 = _ground(b, _interior(blk, layout), ids.terrain, "grass", GRASS)
    footprints = []
    for lx0, ly0, lx1, ly1 in _lots(rng, x0, y0, x1, y1):
        m = rng.uniform(1.0, 4.0, 4)
        f = (lx0 + m[0], ly0 + m[1], lx1 - m[2], ly1 - m[3])
        if f[2] - f[0] < 6 or f[3] - f[1] < 6:
            continue
        style = STYLES[int(rng.integers(len(STYLES)))]
        height = rng.uniform(7.0, 10.0) if style == "gable" else rng.uniform(8.0, 32.0)
        add_building(b, rng, Footprint(*f, height=GROUND_Z + height), GROUND_Z, style)
        footprints.append(f)
        # a paved forecourt between the building and the sidewalk
        b.add(
            quad(f[0], ly0, f[2], f[1], GROUND_Z + 0.005),
            ids.sidewalk,
            material_id("concrete"),
            CONCRETE,
        )
    trees = int(rng.poisson(config.trees_per_block))
    for x, y in _scatter(rng, (x0, y0, x1, y1), trees, footprints, clearance=3.0):
        props.add_object(b, props.tree(rng), x, y, GROUND_Z, yaw=rng.uniform(0, 6.3))
    for x, y in _scatter(rng, (x0, y0, x1, y1), int(rng.integers(0, 5)), footprints, clearance=2.0):
        props.add_object(b, props.bush(rng), x, y, GROUND_Z)
    _bike_rack(b, rng, blk, layout)
    if rng.random() < 0.5:
        # a fence along one yard edge, behind the sidewalk
        along_x = rng.random() < 0.5
        if along_x:
            yy = y0 + 0.3 if rng.random() < 0.5 else y1 - 0.3
            props.add_object(b, props.fence_run(x1 - x0 - 1.0), x0 + 0.5, yy, GROUND_Z)
        else:
            xx = x0 + 0.3 if rng.random() < 0.5 else x1 - 0.3
            props.add_object(
                b, props.fence_run(y1 - y0 - 1.0), xx, y0 + 0.5, GROUND_Z, yaw=np.pi / 2
            )
    return footprints


def _bike_rack(b: MeshBuilder, rng: np.random.Generator, blk: Block, layout: CityLayout) -> None:
    """A few parked bicycles at the back of the sidewalk, parallel to the kerb."""
    n = int(rng.integers(0, 4))
    if n == 0:
        return
    along = rng.uniform(6.0, blk.width - 6.0 - 0.9 * n)
    y = blk.y0 + layout.sidewalk_width - 0.35
    for k in range(n):
        props.add_object(
            b,
            props.bicycle(rng),
            blk.x0 + along + 0.9 * k,
            y,
            KERB_HEIGHT_M,
            yaw=np.pi / 2 + rng.normal(0, 0.05),
        )


def add_park(
    b: MeshBuilder, blk: Block, layout: CityLayout, config: SceneConfig, rng: np.random.Generator
) -> list[Rect]:
    """Rolling lawn, a pond, crossing footpaths, many trees, benches and standing persons."""
    ids = class_ids()
    x0, y0, x1, y1 = _interior(blk, layout)
    cell = 1.0
    shape = grid_shape(x0, y0, x1, y1, cell)
    xs, ys = np.meshgrid(np.linspace(x0, x1, shape[1]), np.linspace(y0, y1, shape[0]))
    phase = rng.uniform(0, 2 * np.pi, 4)
    hills = 0.5 * (1 + np.sin(xs / 9.0 + phase[0]) * np.cos(ys / 11.0 + phase[1]))
    hills *= 0.9 * rng.uniform(0.5, 1.0)
    cx, cy = (x0 + x1) / 2, (y0 + y1) / 2
    # footpaths cross the park through its centre: keep the lawn flat near them
    path_w = 2.5
    near_path = np.minimum(np.abs(xs - cx), np.abs(ys - cy))
    edge = np.minimum.reduce([xs - x0, x1 - xs, ys - y0, y1 - ys])
    height = hills * np.clip((near_path - path_w) / 4.0, 0, 1) * np.clip(edge / 4.0, 0, 1)
    # a pond in one quadrant: an elliptic hollow filled with water
    qx, qy = (
        cx + np.sign(rng.uniform(-1, 1)) * (x1 - x0) / 4,
        cy + np.sign(rng.uniform(-1, 1)) * (y1 - y0) / 4,
    )
    ax, ay = (x1 - x0) / 4 - 3.5, (y1 - y0) / 4 - 3.5
    pond = None
    if ax > 2 and ay > 2:
        r = ((xs - qx) / ax) ** 2 + ((ys - qy) / ay) ** 2
        height = np.where(r < 1.3, -0.6 * np.clip(1.3 - r, 0, 1) / 1.3 - 0.05, height)
        pond = (qx, qy, ax * 1.05, ay * 1.05)
    b.add(
        heightfield(x0, y0, x1, y1, cell, height=GROUND_Z + height),
        ids.terrain,
        material_id("grass"),
        GRASS,
    )
    if pond is not None:
        _add_pond_water(b, pond)
    for rect in (
        (x0, cy - path_w / 2, x1, cy + path_w / 2),
        (cx - path_w / 2, y0, cx + path_w / 2, y1),
    ):
        b.add(quad(*rect, GROUND_Z + 0.02), ids.sidewalk, material_id("concrete"), CONCRETE)
    avoid = [(x0, cy - path_w, x1, cy + path_w), (cx - path_w, y0, cx + path_w, y1)]
    if pond is not None:
        avoid.append((pond[0] - pond[2], pond[1] - pond[3], pond[0] + pond[2], pond[1] + pond[3]))
    _add_park_props(
        b, rng, (x0, y0, x1, y1), avoid, trees_per_block=config.trees_per_block, path_w=path_w
    )
    return []


def _add_pond_water(b: MeshBuilder, pond: tuple[float, float, float, float]) -> None:
    """The pond's water surface: a fan of quads over its ellipse."""
    px, py, rx, ry = pond
    ang = np.linspace(0, 2 * np.pi, 25)[:-1]
    ring = np.stack([px + rx * np.cos(ang), py + ry * np.sin(ang)], 1)
    centre = np.array([px, py])
    corners = np.stack(
        [
            np.repeat(centre[None], len(ang), 0),
            ring,
            np.roll(ring, -1, 0),
            np.repeat(centre[None], len(ang), 0),
        ],
        1,
    )
    water = np.concatenate([corners, np.full((*corners.shape[:2], 1), GROUND_Z - 0.12)], -1)
    b.add(quads(water), class_ids().water, material_id("water"), (0.04, 0.08, 0.09))


def _add_park_props(
    b: MeshBuilder,
    rng: np.random.Generator,
    area: tuple[float, float, float, float],
    avoid: list[Rect],
    *,
    trees_per_block: float,
    path_w: float,
) -> None:
    """Trees, bushes, benches along the path and a group of persons talking on it."""
    x0, y0, x1, y1 = area
    cx, cy = (x0 + x1) / 2, (y0 + y1) / 2
    trees = int(rng.poisson(3 * trees_per_block))
    for x, y in _scatter(rng, area, trees, avoid, clearance=3.5):
        props.add_object(b, props.tree(rng), x, y, GROUND_Z, yaw=rng.uniform(0, 6.3))
    for x, y in _scatter(rng, area, int(rng.integers(2, 8)), avoid, clearance=2.0):
        props.add_object(b, props.bush(rng), x, y, GROUND_Z)
    for k in range(int(rng.integers(2, 5))):
        along = rng.uniform(x0 + 3, x1 - 3)
        props.add_object(
            b, props.bench(), along, cy + (path_w / 2 + 0.5) * (1 if k % 2 else -1), GROUND_Z
        )
    gx, gy = cx + rng.uniform(-8, 8), cy
    for k in range(int(rng.integers(2, 4))):
        a = float(2 * np.pi * k / 3 + rng.uniform(-0.3, 0.3))
        props.add_object(
            b,
            props.person(rng),
            gx + 0.7 * np.cos(a),
            gy + 0.7 * np.sin(a),
            GROUND_Z + 0.02,
            yaw=a + np.pi,
        )


def add_parking_lot(
    b: MeshBuilder, blk: Block, layout: CityLayout, config: SceneConfig, rng: np.random.Generator
) -> list[Rect]:
    """Asphalt car park with bay lines, parked cars and trucks, light poles and a fence."""
    ids = class_ids()
    x0, y0, x1, y1 = _ground(b, _interior(blk, layout), ids.road, "asphalt", ASPHALT)
    bay_w, bay_l, aisle = 2.6, 5.0, 6.5
    rows = np.arange(y0 + 1.0, y1 - bay_l, bay_l + aisle / 2)
    lines: list[Part] = []
    for r, ry in enumerate(rows):
        facing = np.pi / 2 if r % 2 == 0 else -np.pi / 2
        for bx in np.arange(x0 + 2.0, x1 - 2.0 - bay_w, bay_w):
            lines.append(quad(bx - 0.06, ry, bx + 0.06, ry + bay_l, GROUND_Z + 0.01))
            if rng.random() < 0.6:
                is_truck = rng.random() < config.truck_fraction / 2
                if is_truck:
                    continue
                pieces = props.car(rng, running=False)
                props.add_object(b, pieces, bx + bay_w / 2, ry + bay_l / 2, GROUND_Z, yaw=facing)
    if lines:
        b.add(merge(lines), ids.road, material_id("road_paint"), PAINT)
    for x in np.arange(x0 + 6, x1 - 3, 18.0):
        props.add_object(b, props.street_lamp(), x, y0 + 0.5, GROUND_Z, yaw=np.pi / 2)
    props.add_object(b, props.fence_run(x1 - x0 - 12.0), x0 + 6.0, y1 - 0.3, GROUND_Z)
    return []
