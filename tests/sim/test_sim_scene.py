"""The procedural city: determinism, every class present, objects where they belong."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from semfuse_cli.sim.classes import class_ids, class_names
from semfuse_cli.sim.config import SimConfig
from semfuse_cli.sim.layout import KERB_HEIGHT_M
from semfuse_cli.sim.materials import MATERIALS, material_id
from semfuse_cli.sim.scene import build_scene
from semfuse_cli.taxonomy import load_taxonomy

SCENE = build_scene(SimConfig())


def test_class_ids_come_from_the_taxonomy() -> None:
    tax = load_taxonomy()
    ids = class_ids()
    assert ids.num_classes == tax.num_classes == len(class_names())
    assert (ids.road, ids.person, ids.truck, ids.unlabeled) == (
        tax.id_of("road"),
        tax.id_of("person"),
        tax.id_of("truck"),
        tax.unlabeled_id,
    )
    assert ids.boxed == (9, 10, 11, 12)


def test_same_seed_same_scene_other_seed_other_scene() -> None:
    again = build_scene(SimConfig())
    np.testing.assert_array_equal(again.static.vertices, SCENE.static.vertices)
    np.testing.assert_array_equal(again.static.class_id, SCENE.static.class_id)
    np.testing.assert_array_equal(again.actors.s0, SCENE.actors.s0)
    other = build_scene(replace(SimConfig(), seed=1))
    assert other.static.num_triangles != SCENE.static.num_triangles or not np.array_equal(
        other.static.vertices, SCENE.static.vertices
    )


def test_every_surface_class_and_every_moving_class_occurs() -> None:
    ids = class_ids()
    static = set(np.unique(SCENE.static.class_id).tolist())
    moving = set(np.unique(SCENE.actors.mesh.class_id).tolist())
    surfaces = set(range(ids.num_classes)) - {ids.sky}
    assert surfaces <= static | moving
    assert {ids.person, ids.bicycle, ids.car, ids.truck} <= moving
    assert SCENE.static.material.max() < len(MATERIALS)
    assert np.all(SCENE.static.albedo >= 0) and np.all(SCENE.static.albedo <= 1)


def test_agents_are_boxed_objects_with_warm_parts() -> None:
    ids = class_ids()
    cls = SCENE.instance_class[SCENE.actors.mesh.instance]
    assert set(np.unique(cls).tolist()) <= set(ids.boxed)
    warm = {material_id(n) for n in ("skin", "clothing", "engine", "tyre_warm")}
    assert warm <= set(np.unique(SCENE.actors.mesh.material).tolist())


def test_persons_walk_on_sidewalks_and_vehicles_drive_on_the_road() -> None:
    ids = class_ids()
    actors = SCENE.actors
    pos, _ = actors.placement(3.0)
    walkers = actors.class_id == ids.person
    assert np.all(np.isin(pos[walkers, 2], [KERB_HEIGHT_M, 0.0]))  # crossing persons: road
    vehicles = np.isin(actors.class_id, [ids.car, ids.truck, ids.bicycle])
    np.testing.assert_allclose(pos[vehicles, 2], 0.0)
    x0, y0, x1, y1 = SCENE.layout.extent
    assert np.all((pos[:, 0] > x0) & (pos[:, 0] < x1) & (pos[:, 1] > y0) & (pos[:, 1] < y1))


def test_the_route_follows_the_streets_around_its_block() -> None:
    layout = SCENE.layout
    blk = layout.block(1, 1)
    pts = SCENE.route.points
    # the UAV flies the road centre lines around block (1, 1)
    gap = layout.road_width / 2
    assert pts[:, 0].min() == pytest.approx(blk.x0 - gap) and pts[:, 0].max() == pytest.approx(
        blk.x1 + gap
    )
    assert pts[:, 1].min() == pytest.approx(blk.y0 - gap) and pts[:, 1].max() == pytest.approx(
        blk.y1 + gap
    )
