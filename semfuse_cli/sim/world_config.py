"""Validated settings of the world: the city, the platform's motion and the ground truth."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar, Literal

from semfuse_cli.sim._checks import choice, flag, integer, number, vector
from semfuse_cli.sim.errors import SimConfigError

PlatformKind = Literal["uav", "car"]
PLATFORM_KINDS: tuple[str, ...] = ("uav", "car")


@dataclass(frozen=True, slots=True)
class PlatformConfig:
    """How the sensor platform moves.

    Attributes:
        kind: ``uav`` (flies above the streets of a loop around city blocks, nose along the
            path, banking in turns) or ``car`` (drives the right lane of that loop).
        height_m: height of ``base_link`` above the road (UAV altitude; 0 for a car, whose
            ``base_link`` is on the ground below the rear axle).
        speed_mps: ground speed along the path.
        loop_blocks: the route circles this many blocks (x, y) from the grid corner
            ``route_origin_block``.
        route_origin_block: (i, j) block index where the loop's lower-left corner sits.
        start_fraction: where on the loop the flight starts (0..1 of its length).
        wobble_deg: amplitude of small attitude oscillations (UAV hover control).
        altitude_wave_m: amplitude of a slow altitude oscillation (UAV).
    """

    SECTION: ClassVar[str] = "platform"
    kind: PlatformKind = "uav"
    height_m: float = 12.0
    speed_mps: float = 3.0
    loop_blocks: tuple[int, int] = (1, 1)
    route_origin_block: tuple[int, int] = (1, 1)
    start_fraction: float = 0.0
    wobble_deg: float = 0.6
    altitude_wave_m: float = 0.8

    def __post_init__(self) -> None:
        s = self.SECTION
        choice(f"{s}.kind", self.kind, PLATFORM_KINDS)
        number(f"{s}.height_m", self.height_m, 0.0, 500.0)
        number(f"{s}.speed_mps", self.speed_mps, 0.0, 60.0)
        for key in ("loop_blocks", "route_origin_block"):
            value = getattr(self, key)
            if not isinstance(value, tuple) or len(value) != 2:
                raise SimConfigError(f"{s}.{key} must be two integers, got {value!r}.")
            for i, v in enumerate(value):
                integer(f"{s}.{key}[{i}]", v, 1 if key == "loop_blocks" else 0, 64)
        number(f"{s}.start_fraction", self.start_fraction, 0.0, 1.0)
        number(f"{s}.wobble_deg", self.wobble_deg, 0.0, 20.0)
        number(f"{s}.altitude_wave_m", self.altitude_wave_m, 0.0, 50.0)


@dataclass(frozen=True, slots=True)
class SceneConfig:
    """The procedural city (all counts are drawn from the seed).

    Attributes:
        blocks: city blocks along x and y; the route must fit inside.
        block_size_m: (min, max) side length of a block, sidewalk included.
        road_width_m: kerb to kerb (two lanes and two parking strips).
        sidewalk_width_m: ring around every block.
        persons_per_100m / cars_per_100m / cyclists_per_100m: moving agents per 100 m of
            their loops (sidewalk loops for persons, lanes for vehicles).
        parked_per_100m: parked cars (and some trucks) per 100 m of kerb.
        truck_fraction: share of vehicles that are trucks.
        trees_per_block: mean tree count in a building block (parks get more).
        sun_elevation_deg / sun_azimuth_deg: direction to the sun (azimuth from +x, ccw).
        shadows: cast shadows (one more ray per camera pixel); unlit surfaces get only sky
            light and no sun heating.
        route_actors: extra persons, a cyclist and cars placed just ahead of the platform's
            start so that the first seconds show every dynamic class.
    """

    SECTION: ClassVar[str] = "scene"
    blocks: tuple[int, int] = (3, 3)
    block_size_m: tuple[float, float] = (45.0, 70.0)
    road_width_m: float = 10.0
    sidewalk_width_m: float = 3.0
    persons_per_100m: float = 2.5
    cars_per_100m: float = 1.2
    cyclists_per_100m: float = 0.4
    parked_per_100m: float = 4.0
    truck_fraction: float = 0.15
    trees_per_block: float = 8.0
    sun_elevation_deg: float = 50.0
    sun_azimuth_deg: float = 150.0
    shadows: bool = True
    route_actors: bool = True

    def __post_init__(self) -> None:
        s = self.SECTION
        if not isinstance(self.blocks, tuple) or len(self.blocks) != 2:
            raise SimConfigError(f"{s}.blocks must be two integers, got {self.blocks!r}.")
        for i, v in enumerate(self.blocks):
            integer(f"{s}.blocks[{i}]", v, 1, 64)
        vector(f"{s}.block_size_m", self.block_size_m, 2)
        lo, hi = self.block_size_m
        if not 20.0 <= lo <= hi <= 500.0:
            raise SimConfigError(
                f"{s}.block_size_m must be (min, max) with 20 <= min <= max <= 500, got "
                f"{self.block_size_m!r}."
            )
        number(f"{s}.road_width_m", self.road_width_m, 6.0, 40.0)
        number(f"{s}.sidewalk_width_m", self.sidewalk_width_m, 1.0, 10.0)
        for key in (
            "persons_per_100m",
            "cars_per_100m",
            "cyclists_per_100m",
            "parked_per_100m",
            "trees_per_block",
        ):
            number(f"{s}.{key}", getattr(self, key), 0.0, 100.0)
        number(f"{s}.truck_fraction", self.truck_fraction, 0.0, 1.0)
        number(f"{s}.sun_elevation_deg", self.sun_elevation_deg, 1.0, 90.0)
        number(f"{s}.sun_azimuth_deg", self.sun_azimuth_deg, -360.0, 360.0)
        flag(f"{s}.shadows", self.shadows)
        flag(f"{s}.route_actors", self.route_actors)


@dataclass(frozen=True, slots=True)
class GroundTruthConfig:
    """Ground truth outputs (never needed by the processing pipeline).

    Attributes:
        topics: publish per-point / per-pixel labels, 2-D boxes and the true trajectory on
            the ``/ground_truth/...`` topics.
        annotated_map: write the annotated voxel map (``OUT`` stem + ``.ply`` / ``.yaml``).
        voxel_size_m: its voxel size (the paper's 0.25 m).
        min_box_pixels: visible pixels an object needs for a 2-D box.
    """

    SECTION: ClassVar[str] = "ground_truth"
    topics: bool = True
    annotated_map: bool = True
    voxel_size_m: float = 0.25
    min_box_pixels: int = 12

    def __post_init__(self) -> None:
        s = self.SECTION
        flag(f"{s}.topics", self.topics)
        flag(f"{s}.annotated_map", self.annotated_map)
        number(f"{s}.voxel_size_m", self.voxel_size_m, 0.01, 10.0)
        integer(f"{s}.min_box_pixels", self.min_box_pixels, 1)
