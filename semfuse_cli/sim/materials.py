"""Surface materials: how a surface looks to the camera, the LiDAR and the thermal camera.

Albedo (visible colour) is per triangle in the mesh; a material adds what is shared by a
kind of surface: texture, near-infrared reflectivity (LiDAR), emissivity and temperature
(thermal). Temperatures are offsets from the air temperature plus sun heating
``sun_heating_c * max(0, n . s)`` on lit surfaces, or a fixed body temperature for persons
and running engines.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from semfuse_cli._arrays import F32, Bool
from semfuse_cli.io.strict_yaml import load_yaml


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


def load_table(name: str) -> dict[str, Any]:
    """A data table shipped beside the simulator's modules (``sim/<name>``), read strictly:
    a repeated key is an error, not a silent overwrite that would shift the ids after it."""
    table: dict[str, Any] = load_yaml(Path(__file__).with_name(name).read_text("utf-8"))
    return table


def _load_materials() -> tuple[Material, ...]:
    """The materials of ``materials.yaml``, in material-id order."""
    return tuple(Material(name, **values) for name, values in load_table("materials.yaml").items())


MATERIALS: tuple[Material, ...] = _load_materials()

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
