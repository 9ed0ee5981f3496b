"""Meshes of the objects in the scene, in their own frame (x forward, y left, z up,
origin on the ground below the object's centre), as lists of semantic pieces."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from semfuse_cli.sim.classes import class_ids
from semfuse_cli.sim.materials import load_table, material_id
from semfuse_cli.sim.mesh import (
    MeshBuilder,
    Part,
    box,
    cylinder,
    ellipsoid,
    frustum,
    merge,
)

RGB = tuple[float, float, float]


def _palettes() -> dict[str, tuple[RGB, ...]]:
    """The albedo palettes of ``palettes.yaml``, by name."""
    return {
        name: tuple((float(r), float(g), float(b)) for r, g, b in rows)
        for name, rows in load_table("palettes.yaml").items()
    }


_PALETTES = _palettes()
CAR_COLORS: tuple[RGB, ...] = _PALETTES["car"]
CLOTHES: tuple[RGB, ...] = _PALETTES["clothes"]
SKIN: tuple[RGB, ...] = _PALETTES["skin"]


@dataclass(frozen=True, slots=True)
class Piece:
    """A part of an object with its class, material and albedo."""

    part: Part
    class_id: int
    material: int
    albedo: RGB


def add_object(
    builder: MeshBuilder, pieces: Sequence[Piece], x: float, y: float, z: float, *, yaw: float = 0.0
) -> int:
    """Place an object's pieces at ``(x, y, z)`` turned by ``yaw``; returns its instance id."""
    instance = builder.new_instance()
    for p in pieces:
        builder.add(p.part.placed(x, y, z, yaw), p.class_id, p.material, p.albedo, instance)
    return instance


def _pick(rng: np.random.Generator, options: Sequence[RGB]) -> RGB:
    return options[int(rng.integers(len(options)))]


def _wheel(radius: float, width: float, x: float, y: float) -> Part:
    """A wheel (8-sided cylinder) with its axle along y, touching the ground."""
    w = cylinder(radius, width, 8).moved((0.0, 0.0, -width / 2.0))
    v = w.vertices[:, [0, 2, 1]]  # swap y and z: axis along y
    return Part(v + np.array([x, y, radius]), w.triangles)


def car(rng: np.random.Generator, *, running: bool) -> list[Piece]:
    """A passenger car (~4.4 x 1.8 x 1.5 m); a running one has a hot engine and tyres."""
    ids = class_ids()
    length, width = rng.uniform(4.0, 4.8), rng.uniform(1.7, 1.9)
    height = rng.uniform(1.40, 1.60)
    color = _pick(rng, CAR_COLORS)
    paint, glass = material_id("car_paint"), material_id("car_glass")
    hood = material_id("engine") if running else paint
    tyre = material_id("tyre_warm") if running else material_id("tyre")
    hood_len = 0.26 * length
    body_z, body_h = 0.25, 0.62
    pieces = [
        Piece(
            box(hood_len, width, body_h).moved((length / 2 - hood_len / 2, 0, body_z)),
            ids.car,
            hood,
            color,
        ),
        Piece(
            box(length - hood_len, width, body_h).moved((-hood_len / 2, 0, body_z)),
            ids.car,
            paint,
            color,
        ),
    ]
    cab_len = 0.48 * length
    cab_h = height - body_z - body_h - 0.06
    pieces.append(
        Piece(
            box(cab_len, width * 0.9, cab_h).moved((-0.08 * length, 0, body_z + body_h)),
            ids.car,
            glass,
            (0.04, 0.05, 0.06),
        )
    )
    pieces.append(
        Piece(
            box(cab_len * 0.86, width * 0.86, 0.06).moved(
                (-0.08 * length, 0, body_z + body_h + cab_h)
            ),
            ids.car,
            paint,
            color,
        )
    )
    ax = 0.33 * length
    wheels = [
        _wheel(0.32, 0.22, sx * ax, sy * (width / 2 - 0.08)) for sx in (-1, 1) for sy in (-1, 1)
    ]
    pieces.append(Piece(merge(wheels), ids.car, tyre, (0.03, 0.03, 0.03)))
    return pieces


def truck(rng: np.random.Generator, *, running: bool) -> list[Piece]:
    """A box truck (~8 x 2.5 x 3.6 m): cab in front, cargo box behind."""
    ids = class_ids()
    cargo_len = rng.uniform(5.0, 7.0)
    color = _pick(rng, CAR_COLORS)
    cargo_color = _pick(rng, ((0.75, 0.75, 0.74), (0.55, 0.55, 0.55), (0.5, 0.1, 0.05)))
    paint, glass = material_id("car_paint"), material_id("car_glass")
    engine = material_id("engine") if running else paint
    tyre = material_id("tyre_warm") if running else material_id("tyre")
    cab_len = 2.2
    front = (cab_len + cargo_len) / 2.0
    pieces = [
        Piece(
            box(cab_len, 2.4, 1.3).moved((front - cab_len / 2, 0, 0.5)), ids.truck, engine, color
        ),
        Piece(
            box(cab_len * 0.8, 2.3, 1.1).moved((front - cab_len * 0.55, 0, 1.8)),
            ids.truck,
            glass,
            (0.04, 0.05, 0.06),
        ),
        Piece(
            box(cargo_len, 2.5, 2.9).moved((front - cab_len - cargo_len / 2 - 0.1, 0, 0.7)),
            ids.truck,
            paint,
            cargo_color,
        ),
    ]
    xs = (front - 1.2, front - cab_len - cargo_len * 0.65, front - cab_len - cargo_len * 0.85)
    wheels = [_wheel(0.48, 0.3, x, sy * 1.05) for x in xs for sy in (-1, 1)]
    pieces.append(Piece(merge(wheels), ids.truck, tyre, (0.03, 0.03, 0.03)))
    return pieces


def person(rng: np.random.Generator, *, riding: bool = False) -> list[Piece]:
    """A standing (or cycling) person, 1.6-1.9 m tall, skin and clothing warm."""
    ids = class_ids()
    h = rng.uniform(1.6, 1.9) / 1.75
    shirt, pants, skin = _pick(rng, CLOTHES), _pick(rng, CLOTHES), _pick(rng, SKIN)
    cloth, skin_m = material_id("clothing"), material_id("skin")
    pcls = ids.person
    if riding:
        # seated on a bicycle: hips at saddle height, torso leaning forward
        legs = merge([box(0.14, 0.13, 0.85 * h).moved((0.1, sy * 0.1, 0.05)) for sy in (-1, 1)])
        torso = box(0.24, 0.36, 0.58 * h).rotated_y(0.45).moved((0.0, 0, 0.9 * h))
        head = ellipsoid(0.1, 0.09, 0.12 * h, 4, 8).moved((0.32, 0, 1.5 * h))
        arms = merge([box(0.5, 0.09, 0.09).moved((0.3, sy * 0.2, 1.22 * h)) for sy in (-1, 1)])
    else:
        stride = rng.uniform(-0.12, 0.12)
        legs = merge(
            [box(0.15, 0.14, 0.85 * h).moved((sy * stride, sy * 0.1, 0.0)) for sy in (-1, 1)]
        )
        torso = box(0.24, 0.38, 0.58 * h).moved((0.0, 0, 0.85 * h))
        head = ellipsoid(0.1, 0.09, 0.12 * h, 4, 8).moved((0.0, 0, 1.55 * h))
        arms = merge(
            [box(0.1, 0.09, 0.62 * h).moved((-sy * stride, sy * 0.25, 0.8 * h)) for sy in (-1, 1)]
        )
    return [
        Piece(legs, pcls, cloth, pants),
        Piece(torso, pcls, cloth, shirt),
        Piece(arms, pcls, cloth, shirt),
        Piece(head, pcls, skin_m, skin),
    ]


def bicycle(rng: np.random.Generator) -> list[Piece]:
    """A bicycle (1.75 m long): two thin wheels, frame, saddle and handlebar."""
    ids = class_ids()
    color = _pick(rng, CAR_COLORS)
    frame_m, tyre = material_id("bike_frame"), material_id("tyre")
    wheels = merge([_wheel(0.34, 0.05, x, 0.0) for x in (-0.55, 0.55)])
    frame = merge(
        [
            box(1.0, 0.05, 0.05).moved((0.0, 0, 0.55)),
            box(0.05, 0.05, 0.45).moved((-0.2, 0, 0.4)),
            box(0.05, 0.05, 0.55).moved((0.5, 0, 0.38)),
            box(0.25, 0.1, 0.05).moved((-0.22, 0, 0.88)),  # saddle
            box(0.06, 0.55, 0.04).moved((0.48, 0, 0.95)),  # handlebar
        ]
    )
    return [
        Piece(wheels, ids.bicycle, tyre, (0.03, 0.03, 0.03)),
        Piece(frame, ids.bicycle, frame_m, color),
    ]


def tree(rng: np.random.Generator, *, scale: float = 1.0) -> list[Piece]:
    """A deciduous tree: trunk and a lumpy ellipsoid crown (both vegetation)."""
    ids = class_ids()
    height = float(rng.uniform(5.0, 11.0)) * scale
    trunk_h = height * rng.uniform(0.35, 0.5)
    crown_r = rng.uniform(0.25, 0.4) * height
    crown = ellipsoid(crown_r, crown_r * rng.uniform(0.85, 1.15), (height - trunk_h) * 0.6, 6, 12)
    # lumpy crown: radial jitter per vertex (keeps the mesh closed)
    jitter = 1.0 + 0.15 * np.asarray(rng.standard_normal(crown.vertices.shape[0]))
    crown = Part(crown.vertices * jitter[:, None], crown.triangles)
    crown = crown.moved((0.0, 0.0, trunk_h + (height - trunk_h) * 0.45))
    green = (rng.uniform(0.05, 0.12), rng.uniform(0.16, 0.28), rng.uniform(0.03, 0.07))
    return [
        Piece(
            frustum(0.22 * scale, 0.14 * scale, trunk_h + 0.5, 6, top=False),
            ids.vegetation,
            material_id("bark"),
            (0.20, 0.14, 0.09),
        ),
        Piece(crown, ids.vegetation, material_id("foliage"), green),
    ]


def bush(rng: np.random.Generator) -> list[Piece]:
    ids = class_ids()
    r = rng.uniform(0.5, 1.2)
    part = ellipsoid(r, r * rng.uniform(0.7, 1.3), r * 0.7, 4, 8).moved((0.0, 0.0, r * 0.5))
    return [Piece(part, ids.vegetation, material_id("foliage"), (0.07, 0.2, 0.05))]


def street_lamp() -> list[Piece]:
    """An 7 m lamp post with an arm over the road (+x)."""
    ids = class_ids()
    metal = material_id("metal")
    grey = (0.35, 0.36, 0.38)
    return [
        Piece(cylinder(0.09, 7.0, 8), ids.pole, metal, grey),
        Piece(box(1.6, 0.08, 0.08).moved((0.8, 0, 6.9)), ids.pole, metal, grey),
        Piece(box(0.6, 0.25, 0.15).moved((1.5, 0, 6.75)), ids.pole, metal, (0.6, 0.6, 0.55)),
    ]


def _signal_on_pole(
    pole: tuple[float, float, int, RGB], head: Part, material: str, color: RGB
) -> list[Piece]:
    """A metal pole ``(radius, height, segments, colour)`` carrying ``head``, which counts as
    traffic sign."""
    ids = class_ids()
    radius, height, segments, pole_color = pole
    return [
        Piece(cylinder(radius, height, segments), ids.pole, material_id("metal"), pole_color),
        Piece(head, ids.traffic_sign, material_id(material), color),
    ]


def traffic_sign(rng: np.random.Generator) -> list[Piece]:
    """A sign post: metal pole, retro-reflective plate facing +x."""
    face = _pick(rng, ((0.6, 0.05, 0.04), (0.05, 0.15, 0.5), (0.75, 0.65, 0.05), (0.8, 0.8, 0.8)))
    plate = box(0.04, 0.65, 0.65).moved((0.06, 0, 2.1))
    return _signal_on_pole((0.04, 2.6, 6, (0.5, 0.5, 0.5)), plate, "sign_face", face)


def traffic_light() -> list[Piece]:
    """A traffic light: pole and housing (the housing counts as traffic sign)."""
    housing = box(0.3, 0.35, 1.0).moved((0.1, 0, 2.6))
    return _signal_on_pole((0.08, 3.4, 8, (0.2, 0.2, 0.2)), housing, "plastic", (0.05, 0.05, 0.05))


def fence_run(length: float, height: float = 1.2) -> list[Piece]:
    """A fence along +x from 0 to ``length``: posts every 2.5 m and a panel."""
    ids = class_ids()
    n = max(2, int(length / 2.5) + 1)
    posts = merge([box(0.08, 0.08, height).moved((x, 0, 0)) for x in np.linspace(0, length, n)])
    panel = box(length, 0.03, height * 0.8).moved((length / 2, 0, 0.1))
    return [
        Piece(posts, ids.barrier, material_id("metal"), (0.25, 0.25, 0.25)),
        Piece(panel, ids.barrier, material_id("fence"), (0.3, 0.32, 0.3)),
    ]


def jersey_barrier() -> list[Piece]:
    """A 3 m concrete road barrier."""
    ids = class_ids()
    part = merge([box(3.0, 0.6, 0.3), box(3.0, 0.25, 0.55).moved((0, 0, 0.3))])
    return [Piece(part, ids.barrier, material_id("concrete"), (0.55, 0.54, 0.5))]


def bench() -> list[Piece]:
    ids = class_ids()
    part = merge(
        [
            box(1.8, 0.45, 0.05).moved((0, 0, 0.45)),
            box(1.8, 0.05, 0.4).moved((0, 0.22, 0.5)),
            box(0.08, 0.4, 0.45).moved((-0.8, 0, 0)),
            box(0.08, 0.4, 0.45).moved((0.8, 0, 0)),
        ]
    )
    return [Piece(part, ids.other_object, material_id("wood"), (0.35, 0.22, 0.12))]


def trash_bin() -> list[Piece]:
    ids = class_ids()
    return [
        Piece(cylinder(0.3, 0.95, 8), ids.other_object, material_id("plastic"), (0.08, 0.2, 0.1))
    ]


def traffic_cone() -> list[Piece]:
    ids = class_ids()
    return [
        Piece(
            frustum(0.18, 0.03, 0.7, 8), ids.other_object, material_id("plastic"), (0.8, 0.25, 0.02)
        )
    ]
