"""Buildings of varied shape and height: boxes, L-shapes, stepped towers and gabled houses,
with window grids on every facade and clutter on flat roofs."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from semfuse_cli.sim.classes import class_ids
from semfuse_cli.sim.materials import material_id
from semfuse_cli.sim.mesh import MeshBuilder, Part, boxes, prism_roof, quad, quads

FACADES = (
    (0.55, 0.52, 0.46),
    (0.66, 0.60, 0.50),
    (0.42, 0.24, 0.18),
    (0.72, 0.72, 0.69),
    (0.36, 0.37, 0.39),
    (0.60, 0.45, 0.30),
    (0.50, 0.55, 0.58),
)
STYLES = ("box", "lshape", "stepped", "gable")


@dataclass(frozen=True, slots=True)
class Footprint:
    """An axis-aligned building footprint and height (metres)."""

    x0: float
    y0: float
    x1: float
    y1: float
    height: float


def walls(f: Footprint, z0: float) -> Part:
    """The four vertical walls of the box over ``f`` from ``z0`` up to ``f.height``."""
    x0, y0, x1, y1, z1 = f.x0, f.y0, f.x1, f.y1, f.height
    c = np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]])
    a, b = c, np.roll(c, -1, axis=0)
    corners = np.stack(
        [
            np.c_[a, np.full(4, z0)],
            np.c_[b, np.full(4, z0)],
            np.c_[b, np.full(4, z1)],
            np.c_[a, np.full(4, z1)],
        ],
        1,
    )
    return quads(corners)


def window_grid(
    f: Footprint,
    z0: float,
    *,
    width: float,
    height: float,
    spacing: float,
    floor: float,
) -> Part:
    """Window quads 3 cm in front of every wall of a box, ``spacing`` apart, one row per floor."""
    x0, y0, x1, y1, z1 = f.x0, f.y0, f.x1, f.y1, f.height
    out = []
    edges = [
        ((x0, y0), (x1, y0), (0.0, -1.0)),
        ((x1, y0), (x1, y1), (1.0, 0.0)),
        ((x1, y1), (x0, y1), (0.0, 1.0)),
        ((x0, y1), (x0, y0), (-1.0, 0.0)),
    ]
    floors = np.arange(z0 + 0.9, z1 - height - 0.3, floor)
    for a, b, n in edges:
        pa, pb, nn = np.array(a), np.array(b), np.array(n)
        length = float(np.linalg.norm(pb - pa))
        count = int((length - 1.0) // spacing)
        if count < 1 or floors.size == 0:
            continue
        u = (pb - pa) / length
        centres = (length - (count - 1) * spacing) / 2.0 + spacing * np.arange(count)
        # (floors, columns, 4 corners, 3)
        along = centres[None, :, None] + np.array([-1, 1, 1, -1])[None, None, :] * width / 2.0
        up = floors[:, None, None] + np.array([0, 0, 1, 1])[None, None, :] * height
        along, up = np.broadcast_arrays(along, up)
        xy = pa + along[..., None] * u + 0.03 * nn
        out.append(np.concatenate([xy, up[..., None]], -1).reshape(-1, 4, 3))
    if not out:
        return Part(np.zeros((0, 3)), np.zeros((0, 3), np.int64))
    return quads(np.concatenate(out))


def _box_building(
    b: MeshBuilder,
    f: Footprint,
    z0: float,
    *,
    color: tuple[float, float, float],
    win: dict[str, float],
    instance: int,
    roof: bool = True,
) -> None:
    ids = class_ids()
    b.add(
        walls(f, z0),
        ids.building,
        material_id("facade"),
        color,
        instance,
    )
    b.add(
        window_grid(f, z0, **win),
        ids.building,
        material_id("glass"),
        (0.08, 0.10, 0.13),
        instance,
    )
    if roof:
        b.add(
            quad(f.x0, f.y0, f.x1, f.y1, f.height),
            ids.building,
            material_id("roof"),
            (0.16, 0.15, 0.14),
            instance,
        )


def _roof_clutter(b: MeshBuilder, f: Footprint, rng: np.random.Generator, instance: int) -> None:
    """Parapet ring and rooftop units (HVAC boxes) of a flat roof."""
    ids = class_ids()
    t, h = 0.25, 0.6
    w, d = f.x1 - f.x0, f.y1 - f.y0
    centres = [
        ((f.x0 + f.x1) / 2, f.y0 + t / 2, f.height),
        ((f.x0 + f.x1) / 2, f.y1 - t / 2, f.height),
        (f.x0 + t / 2, (f.y0 + f.y1) / 2, f.height),
        (f.x1 - t / 2, (f.y0 + f.y1) / 2, f.height),
    ]
    sizes = [(w, t, h), (w, t, h), (t, d, h), (t, d, h)]
    b.add(boxes(centres, sizes), ids.building, material_id("concrete"), (0.4, 0.4, 0.38), instance)
    n = int(rng.integers(0, 4))
    if n and w > 6 and d > 6:
        c = np.c_[
            rng.uniform(f.x0 + 2, f.x1 - 2, n),
            rng.uniform(f.y0 + 2, f.y1 - 2, n),
            np.full(n, f.height),
        ]
        s = np.c_[rng.uniform(1.0, 3.0, (n, 2)), rng.uniform(0.8, 2.0, n)]
        b.add(boxes(c, s), ids.building, material_id("metal"), (0.5, 0.5, 0.5), instance)


def add_building(
    b: MeshBuilder, rng: np.random.Generator, f: Footprint, base_z: float, style: str
) -> int:
    """Add one building on ``f`` standing on ``base_z``; returns its instance id."""
    ids = class_ids()
    instance = b.new_instance()
    color = FACADES[int(rng.integers(len(FACADES)))]
    office = style in ("stepped", "box") and rng.random() < 0.4
    win = (
        {"width": 2.4, "height": 2.0, "spacing": 2.8, "floor": 3.4}
        if office
        else {"width": 1.2, "height": 1.5, "spacing": 3.0, "floor": 3.0}
    )
    w, d = f.x1 - f.x0, f.y1 - f.y0
    if style == "gable":
        eave = min(f.height, 7.0)
        body = Footprint(f.x0, f.y0, f.x1, f.y1, eave)
        _box_building(b, body, base_z, color=color, win=win, instance=instance, roof=False)
        ridge = prism_roof(max(w, d), min(w, d), rng.uniform(2.5, 4.0))
        if d > w:
            ridge = ridge.rotated_z(np.pi / 2)
        b.add(
            ridge.moved(((f.x0 + f.x1) / 2, (f.y0 + f.y1) / 2, eave)),
            ids.building,
            material_id("roof_tiles"),
            (0.42, 0.16, 0.10),
            instance,
        )
        return instance
    if style == "lshape" and w > 12 and d > 12:
        fx = rng.uniform(0.4, 0.6)
        wing_a = Footprint(f.x0, f.y0, f.x1, f.y0 + d * fx, f.height)
        wing_b = Footprint(f.x0, f.y0, f.x0 + w * fx, f.y1, f.height * rng.uniform(0.6, 1.0))
        for wing in (wing_a, wing_b):
            _box_building(b, wing, base_z, color=color, win=win, instance=instance)
            _roof_clutter(b, wing, rng, instance)
        return instance
    if style == "stepped" and w > 10 and d > 10:
        low = Footprint(f.x0, f.y0, f.x1, f.y1, f.height * rng.uniform(0.35, 0.55))
        inset = min(w, d) * rng.uniform(0.15, 0.3)
        top = Footprint(f.x0 + inset, f.y0 + inset, f.x1 - inset, f.y1 - inset, f.height)
        _box_building(b, low, base_z, color=color, win=win, instance=instance)
        _box_building(b, top, low.height, color=color, win=win, instance=instance)
        _roof_clutter(b, top, rng, instance)
        return instance
    _box_building(b, f, base_z, color=color, win=win, instance=instance)
    _roof_clutter(b, f, rng, instance)
    return instance
