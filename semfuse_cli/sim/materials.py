"""Surface materials: how a surface looks to the camera, the LiDAR and the thermal camera.

Albedo (visible colour) is per triangle in the mesh; a material adds what is shared by a
kind of surface: texture, near-infrared reflectivity (LiDAR), emissivity and temperature
(thermal). Temperatures are offsets from the air temperature plus sun heating
``sun_heating_c * max(0, n . s)`` on lit surfaces, or a fixed body temperature for persons
and running engines.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from semfuse_cli._arrays import F32, Bool


@dataclass(frozen=True, slots=True)
class Material:
    """One surface kind.

    Attributes:
        name: key used by the scene builder.
        texture_amp: relative albedo variation of the procedural texture.
        texture_scale_m: cell size of its fine octave (the coarse one is 8x).
        nir_reflectivity: Lambertian reflectance at the LiDAR wavelength (0..1).
        retroreflective: sign faces and road paint: reflectivity beyond 100 % (Ouster codes
            101..255) and long range.
        lidar_dropout: extra probability that a return is lost (glass, water).
        emissivity: thermal emissivity; the rest reflects the (cold) sky.
        temp_offset_c: temperature above the air.
        sun_heating_c: extra heating of a surface facing the sun.
        fixed_temp_c: absolute temperature (skin, clothing, engines), or None.
    """

    name: str
    texture_amp: float
    texture_scale_m: float
    nir_reflectivity: float
    retroreflective: bool
    lidar_dropout: float
    emissivity: float
    temp_offset_c: float
    sun_heating_c: float
    fixed_temp_c: float | None = None


MATERIALS: tuple[Material, ...] = (
    Material("asphalt", 0.35, 0.06, 0.17, False, 0.0, 0.95, 0.5, 8.0),
    Material("road_paint", 0.10, 0.10, 0.65, True, 0.0, 0.93, 0.0, 5.0),
    Material("concrete", 0.22, 0.12, 0.35, False, 0.0, 0.94, 0.0, 6.0),
    Material("facade", 0.12, 0.25, 0.40, False, 0.0, 0.92, 0.5, 6.0),
    Material("glass", 0.04, 0.50, 0.06, False, 0.55, 0.84, 0.0, 2.0),
    Material("roof", 0.25, 0.15, 0.20, False, 0.0, 0.93, 2.0, 24.0),
    Material("roof_tiles", 0.18, 0.20, 0.35, False, 0.0, 0.92, 1.5, 20.0),
    Material("grass", 0.30, 0.08, 0.50, False, 0.0, 0.97, -1.0, 4.0),
    Material("soil", 0.25, 0.10, 0.30, False, 0.0, 0.95, 0.0, 9.0),
    Material("foliage", 0.35, 0.15, 0.55, False, 0.05, 0.98, -2.0, 1.5),
    Material("bark", 0.20, 0.05, 0.30, False, 0.0, 0.95, -0.5, 3.0),
    Material("metal", 0.08, 0.20, 0.45, False, 0.0, 0.30, 0.0, 8.0),
    Material("sign_face", 0.03, 0.20, 0.90, True, 0.0, 0.90, 0.0, 6.0),
    Material("fence", 0.15, 0.10, 0.35, False, 0.10, 0.80, 0.0, 6.0),
    Material("car_paint", 0.03, 0.30, 0.35, False, 0.0, 0.88, 0.0, 12.0),
    Material("car_glass", 0.02, 0.50, 0.08, False, 0.40, 0.85, 0.0, 3.0),
    Material("tyre", 0.05, 0.05, 0.08, False, 0.0, 0.95, 4.0, 6.0),
    Material("engine", 0.03, 0.30, 0.35, False, 0.0, 0.90, 0.0, 0.0, 55.0),
    Material("tyre_warm", 0.05, 0.05, 0.08, False, 0.0, 0.95, 0.0, 0.0, 38.0),
    Material("skin", 0.05, 0.05, 0.45, False, 0.0, 0.98, 0.0, 0.0, 34.0),
    Material("clothing", 0.10, 0.04, 0.40, False, 0.0, 0.95, 0.0, 0.0, 31.0),
    Material("bike_frame", 0.03, 0.10, 0.40, False, 0.10, 0.35, 0.0, 6.0),
    Material("water", 0.10, 0.40, 0.03, False, 0.85, 0.98, -4.0, 1.0),
    Material("wood", 0.25, 0.05, 0.40, False, 0.0, 0.92, 0.0, 8.0),
    Material("plastic", 0.05, 0.10, 0.30, False, 0.0, 0.92, 0.0, 8.0),
)

MATERIAL_IDS: dict[str, int] = {m.name: i for i, m in enumerate(MATERIALS)}


def material_id(name: str) -> int:
    """Index of the material ``name`` (raises ``KeyError`` listing the known ones)."""
    try:
        return MATERIAL_IDS[name]
    except KeyError:
        raise KeyError(f"unknown material {name!r}; known: {', '.join(MATERIAL_IDS)}") from None


@dataclass(frozen=True, slots=True, eq=False)
class MaterialTable:
    """The materials as arrays indexed by material id (``(M,) float32`` each, ``fixed`` NaN
    where a material follows the air temperature)."""

    texture_amp: F32
    texture_inv_scale: F32
    nir_reflectivity: F32
    retroreflective: Bool
    lidar_dropout: F32
    emissivity: F32
    temp_offset_c: F32
    sun_heating_c: F32
    fixed_temp_c: F32


def material_table() -> MaterialTable:
    """:data:`MATERIALS` as arrays for vectorized lookups."""

    def col(values: list[float]) -> F32:
        return np.asarray(values, np.float32)

    return MaterialTable(
        texture_amp=col([m.texture_amp for m in MATERIALS]),
        texture_inv_scale=col([1.0 / m.texture_scale_m for m in MATERIALS]),
        nir_reflectivity=col([m.nir_reflectivity for m in MATERIALS]),
        retroreflective=np.asarray([m.retroreflective for m in MATERIALS]),
        lidar_dropout=col([m.lidar_dropout for m in MATERIALS]),
        emissivity=col([m.emissivity for m in MATERIALS]),
        temp_offset_c=col([m.temp_offset_c for m in MATERIALS]),
        sun_heating_c=col([m.sun_heating_c for m in MATERIALS]),
        fixed_temp_c=col([np.nan if m.fixed_temp_c is None else m.fixed_temp_c for m in MATERIALS]),
    )
