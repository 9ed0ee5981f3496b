"""Thermal image formation: raw 16-bit radiometric counts, no automatic gain control.

Surface temperature: a fixed body temperature (skin, clothing, running engines and tyres)
or ``T_air + offset_m + sun_heating_m * max(0, n . s) * lit``. The camera sees the apparent
temperature ``T_app = eps_m * T + (1 - eps_m) * T_sky`` (low-emissivity metal and glass
mirror the cold sky), and the sky itself at ``T_sky`` near the zenith, warming towards the
horizon. Counts ``= counts_at_0c + counts_per_kelvin * T_app``, blurred by the lens, plus a
fixed per-pixel offset pattern and temporal noise, quantized to ``uint16``.
"""

from __future__ import annotations

import cv2
import numpy as np

from semfuse_cli._arrays import F32, U16, Bool
from semfuse_cli.sim.camera import CameraModel, View
from semfuse_cli.sim.config import ThermalConfig
from semfuse_cli.sim.rng import stream
from semfuse_cli.sim.surfaces import Surfaces
from semfuse_cli.sim.texture import value_noise


def fixed_pattern(model: CameraModel, config: ThermalConfig, seed: int) -> F32:
    """``(H, W) float32`` per-pixel offsets (column stripes and pixel noise) of one camera."""
    rng = stream(seed, "thermal_fpn")
    h, w = model.shape
    cols = rng.standard_normal(w).astype(np.float32) * 0.6
    pix = rng.standard_normal((h, w)).astype(np.float32) * 0.8
    return ((cols[None, :] + pix) * np.float32(config.fixed_pattern_counts)).astype(np.float32)


def apparent_temperature(
    view: View, surfaces: Surfaces, lit: Bool | None, config: ThermalConfig
) -> F32:
    """``(N,) float32`` apparent temperature (deg C) of every pixel's ray."""
    hits = view.hits
    materials = surfaces.materials
    mat = surfaces.caster.material[hits.triangle]
    direct = surfaces.direct_sun(hits.normal, lit)
    surface = (
        np.float32(config.ambient_c)
        + materials.temp_offset_c[mat]
        + materials.sun_heating_c[mat] * direct
    )
    # a little spatial variation (patches of wetness, material ageing)
    surface = surface + 0.6 * value_noise(view.points, materials.texture_inv_scale[mat] * 0.25)
    fixed = materials.fixed_temp_c[mat]
    surface = np.where(np.isnan(fixed), surface, fixed)
    eps = materials.emissivity[mat]
    sky_up = np.clip(view.directions[:, 2], 0.0, 1.0)
    t_sky = np.float32(config.sky_c) + (
        np.float32(config.ambient_c - config.sky_c) * 0.7 * (1.0 - np.sqrt(sky_up))
    )
    apparent = eps * surface + (1.0 - eps) * np.float32(config.sky_c)
    return np.where(hits.hit, apparent, t_sky).astype(np.float32)


def render_thermal(
    view: View,
    model: CameraModel,
    surfaces: Surfaces,
    *,
    lit: Bool | None,
    config: ThermalConfig,
    pattern: F32,
    rng: np.random.Generator,
) -> U16:
    """``(H, W) uint16`` raw counts (``mono16``) of ``view``."""
    h, w = model.shape
    temp = apparent_temperature(view, surfaces, lit, config).reshape(h, w)
    counts = np.float32(config.counts_at_0c) + np.float32(config.counts_per_kelvin) * temp
    if config.blur_sigma_px > 0:
        counts = np.asarray(cv2.GaussianBlur(counts, (0, 0), config.blur_sigma_px), np.float32)
    counts = counts + pattern
    if config.noise_counts > 0:
        counts += rng.standard_normal((h, w), dtype=np.float32) * np.float32(config.noise_counts)
    out: U16 = np.clip(np.round(counts), 0, 65535).astype(np.uint16)
    return out
