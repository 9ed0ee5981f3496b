"""The procedural urban scene: static geometry, moving agents and the platform's route,
all drawn from one seed."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from semfuse_cli._arrays import F64, U8
from semfuse_cli.sim import blocks, props, streets
from semfuse_cli.sim.actors import ActorBuilder, Actors
from semfuse_cli.sim.classes import class_ids
from semfuse_cli.sim.config import SimConfig
from semfuse_cli.sim.layout import (
    KERB_HEIGHT_M,
    Block,
    CityLayout,
    lane_loop,
    plan_city,
    platform_loop,
    sidewalk_loop,
)
from semfuse_cli.sim.mesh import Mesh, MeshBuilder
from semfuse_cli.sim.paths import PathLoop, rounded_rect
from semfuse_cli.sim.rng import stream


@dataclass(frozen=True, slots=True, eq=False)
class Scene:
    """Everything the sensors can see.

    Attributes:
        static: buildings, roads, vegetation, parked vehicles, ... in the map frame.
        actors: the moving agents (persons, cars, trucks, cyclists).
        layout: the city plan.
        route: the platform's loop; ``start_s`` is where the flight begins on it.
        sun: ``(3,) float64`` unit vector towards the sun.
        instance_class: ``(I,) uint8`` class of each instance id (index 0 = no instance).
    """

    static: Mesh
    actors: Actors
    layout: CityLayout
    route: PathLoop
    start_s: float
    sun: F64
    instance_class: U8


def sun_direction(elevation_deg: float, azimuth_deg: float) -> F64:
    """Unit vector towards the sun (azimuth from +x, counter-clockwise)."""
    el, az = np.radians(elevation_deg), np.radians(azimuth_deg)
    return np.array([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)])


def _block_at(layout: CityLayout, x: float, y: float) -> Block | None:
    for blk in layout.blocks:
        if blk.x0 <= x <= blk.x1 and blk.y0 <= y <= blk.y1:
            return blk
    return None


def _group_blocks(config: SimConfig, layout: CityLayout) -> set[tuple[int, int]]:
    (ox, oy), (lx, ly) = config.platform.route_origin_block, config.platform.loop_blocks
    return {
        (i, j)
        for i in range(ox, ox + lx)
        for j in range(oy, oy + ly)
        if i < layout.nx and j < layout.ny
    }


class _Agents:
    """Places the moving agents; loops are shared by the agents that follow them."""

    def __init__(self, builder: ActorBuilder, layout: CityLayout, rng: np.random.Generator):
        self.b = builder
        self.layout = layout
        self.rng = rng
        self.loops: dict[tuple[int, int, str], PathLoop] = {}

    def loop(self, blk: Block, kind: str) -> PathLoop:
        key = (blk.i, blk.j, kind)
        if key not in self.loops:
            lay = self.layout
            if kind == "walk_cw":
                self.loops[key] = sidewalk_loop(blk, 1.25, clockwise=True)
            elif kind == "walk_ccw":
                self.loops[key] = sidewalk_loop(blk, 1.9, clockwise=False)
            elif kind == "lane":
                self.loops[key] = lane_loop(blk, lay, lay.lane_offset)
            else:
                self.loops[key] = lane_loop(blk, lay, lay.bike_offset)
        return self.loops[key]

    def person(self, blk: Block, kind: str, s0: float, speed: float) -> None:
        self.b.add([props.person(self.rng)], self.loop(blk, kind), s0, speed, KERB_HEIGHT_M)

    def vehicle(self, blk: Block, s0: float, speed: float, truck: bool) -> None:
        pieces = (props.truck if truck else props.car)(self.rng, running=True)
        self.b.add([pieces], self.loop(blk, "lane"), s0, speed, 0.0)

    def cyclist(self, blk: Block, s0: float, speed: float) -> None:
        rider = [
            props.Piece(p.part.moved((-0.2, 0.0, 0.35)), p.class_id, p.material, p.albedo)
            for p in props.person(self.rng, riding=True)
        ]
        self.b.add([props.bicycle(self.rng), rider], self.loop(blk, "bike"), s0, speed, 0.0)


def _populate(
    agents: _Agents, config: SimConfig, layout: CityLayout, ego: set[tuple[int, int]]
) -> None:
    """Agents along every block's sidewalks and lanes, at the configured densities."""
    sc = config.scene
    rng = agents.rng
    car_platform = config.platform.kind == "car"
    for blk in layout.blocks:
        for kind in ("walk_cw", "walk_ccw"):
            loop = agents.loop(blk, kind)
            speed = rng.uniform(1.1, 1.5)
            for s0 in rng.uniform(
                0, loop.length, rng.poisson(sc.persons_per_100m * loop.length / 200)
            ):
                agents.person(blk, kind, float(s0), speed)
        if car_platform and (blk.i, blk.j) in ego:
            continue  # the ego car drives this lane: no one else may
        loop = agents.loop(blk, "lane")
        n = int(rng.poisson(sc.cars_per_100m * loop.length / 100))
        speed = rng.uniform(6.0, 10.0)
        offset = rng.uniform(0, loop.length)
        for k in range(n):
            s0 = offset + loop.length * k / n
            agents.vehicle(blk, float(s0), speed, bool(rng.random() < sc.truck_fraction))
        loop = agents.loop(blk, "bike")
        n = int(rng.poisson(sc.cyclists_per_100m * loop.length / 100))
        speed = rng.uniform(3.5, 5.5)
        offset = rng.uniform(0, loop.length)
        for k in range(n):
            agents.cyclist(blk, float(offset + loop.length * k / n), speed)


def _route_actors(
    agents: _Agents,
    config: SimConfig,
    route: PathLoop,
    start_s: float,
    ego: set[tuple[int, int]],
) -> list[tuple[float, float]]:
    """Agents just ahead of the platform's start, so that the first seconds of every flight
    show persons, a cyclist, a car and a person crossing the street. Returns points that
    parked vehicles must keep clear."""
    rng = agents.rng
    layout = agents.layout
    speed = config.platform.speed_mps
    keep: list[tuple[float, float]] = []

    def ahead(d: float) -> tuple[F64, F64]:
        p = route.position(np.array([start_s + d]))[0]
        h = float(route.heading(np.array([start_s + d]))[0])
        return p, np.array([-np.sin(h), np.cos(h)])  # position, left normal

    side_off = layout.road_width / 2 + layout.sidewalk_width / 2
    if config.platform.kind == "car":
        side_off = layout.lane_offset + layout.sidewalk_width / 2
    for d, left, kind in (
        (14.0, False, "walk_cw"),
        (22.0, False, "walk_ccw"),
        (30.0, False, "walk_cw"),
        (18.0, True, "walk_ccw"),
        (34.0, True, "walk_cw"),
    ):
        p, n = ahead(d + rng.uniform(-2, 2))
        q = p + n * (side_off if left else -side_off)
        blk = _block_at(layout, float(q[0]), float(q[1]))
        if blk is not None:
            loop = agents.loop(blk, kind)
            agents.person(blk, kind, float(loop.project(q[None])[0]), rng.uniform(1.1, 1.5))
    # across the road: oncoming car; on the right or across: a cyclist riding ahead
    p, n = ahead(45.0)
    across = _block_at(layout, *(p + n * (layout.road_width / 2 + 1.0)))
    right = _block_at(layout, *(p - n * (layout.road_width / 2 + 1.0)))
    if across is not None and not (config.platform.kind == "car" and (across.i, across.j) in ego):
        loop = agents.loop(across, "lane")
        agents.vehicle(across, float(loop.project((p + n * 3.0)[None])[0]), 7.0, False)
    bike_blk = across if config.platform.kind == "car" else right
    if bike_blk is not None:
        p, n = ahead(10.0)
        loop = agents.loop(bike_blk, "bike")
        agents.cyclist(bike_blk, float(loop.project(p[None])[0]), max(3.5, speed * 1.2))
    # a person walking back and forth across the street
    keep += _street_crossing(agents, *ahead(24.0))
    return keep


def _street_crossing(agents: _Agents, p: F64, n: F64) -> list[tuple[float, float]]:
    """A person walking back and forth across the street at ``p`` (``n``: the left
    normal); the points parked vehicles must keep clear."""
    rng, layout = agents.rng, agents.layout
    h = np.arctan2(n[1], n[0])
    half = layout.road_width / 2 + 1.0
    ends = np.array([p - n * half, p + n * half])
    t = np.array([np.cos(h + np.pi / 2), np.sin(h + np.pi / 2)]) * 0.3
    crossing = rounded_rect(-half, -0.3, half, 0.3, 0.25)
    pts = crossing.points
    world = p + pts[:, :1] * n + pts[:, 1:] * np.array([n[1], -n[0]])
    loop = PathLoop.from_points(world)
    agents.b.add([props.person(rng)], loop, rng.uniform(0, loop.length), 1.2, 0.0)
    return [(float(q[0]), float(q[1])) for q in (ends[0] + t, ends[1] - t, p)]


def build_scene(config: SimConfig) -> Scene:
    """The scene of ``config`` (depends on the seed and the scene/platform settings only)."""
    seed = config.seed
    layout = plan_city(config.scene, stream(seed, "layout"))
    route = platform_loop(layout, config.platform)
    start_s = config.platform.start_fraction * route.length
    b = MeshBuilder()
    streets.add_ground(b, layout)
    streets.add_sidewalks(b, layout)
    streets.add_markings(b, layout, stream(seed, "markings"))
    streets.add_street_furniture(b, layout, stream(seed, "furniture"))
    streets.add_margin_trees(b, layout, stream(seed, "margin"))
    fill = {
        "buildings": blocks.add_building_block,
        "park": blocks.add_park,
        "parking": blocks.add_parking_lot,
    }
    for k, blk in enumerate(layout.blocks):
        fill[blk.kind](b, blk, layout, config.scene, stream(seed, "block", k))
    ego = _group_blocks(config, layout)
    agents = _Agents(ActorBuilder(b), layout, stream(seed, "agents"))
    keep: list[tuple[float, float]] = []
    if config.scene.route_actors:
        keep = _route_actors(agents, config, route, start_s, ego)
    _populate(agents, config, layout, ego)
    streets.add_parked_vehicles(b, layout, config.scene, stream(seed, "parked"), keep)
    streets.add_roadworks(b, layout, stream(seed, "roadworks"))
    static = b.build()
    actors = agents.b.build()
    return Scene(
        static=static,
        actors=actors,
        layout=layout,
        route=route,
        start_s=start_s,
        sun=sun_direction(config.scene.sun_elevation_deg, config.scene.sun_azimuth_deg),
        instance_class=instance_classes(static, actors.mesh),
    )


def instance_classes(*meshes: Mesh) -> U8:
    """``(I,) uint8`` class of each instance id (index 0: no instance, ``unlabeled``).

    A boxed class (person, bicycle, car, truck) among an object's triangles wins, so a car
    made of paint, glass and tyres is a car; other objects take one of their triangles'
    classes (a sign post is pole or traffic sign; only boxed classes are used downstream).
    """
    ids = class_ids()
    top = max(int(m.instance.max(initial=0)) for m in meshes)
    out = np.full(top + 1, ids.unlabeled, np.uint8)
    priority = np.zeros(256, np.int32)
    for level, boxed in enumerate(ids.boxed, start=1):
        priority[boxed] = level
    best = np.full(top + 1, -1, np.int32)
    for m in meshes:
        if m.num_triangles == 0:
            continue
        rank = priority[m.class_id]
        order = np.lexsort((rank, m.instance))  # by instance, then rank ascending
        inst, cls, rk = m.instance[order], m.class_id[order], rank[order]
        last = np.r_[inst[1:] != inst[:-1], True]  # highest rank of each instance
        better = rk[last] > best[inst[last]]
        out[inst[last][better]] = cls[last][better]
        best[inst[last][better]] = rk[last][better]
    out[0] = ids.unlabeled
    return out
