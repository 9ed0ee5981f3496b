"""Colour image formation: Lambertian shading under sun and sky, procedural texture, sky
gradient, vignetting, sRGB gamma and sensor noise (before JPEG compression).

Linear radiance per pixel: ``L = albedo * (1 + a_m * noise(p)) * (E_sky * (0.6 + 0.4 n_z)
+ E_sun * max(0, n . s) * lit)``, with ``lit`` false in cast shadows; the image value is
``srgb(exposure * vignette * L) * 255 + noise``.
"""

from __future__ import annotations

import numpy as np

from semfuse_cli._arrays import F32, U8, U16, Bool
from semfuse_cli.sim.camera import CameraModel, View
from semfuse_cli.sim.config import CameraConfig
from semfuse_cli.sim.surfaces import Surfaces
from semfuse_cli.sim.texture import value_noise

SKY_IRRADIANCE = 0.32
SUN_IRRADIANCE = 0.92
_HORIZON = np.array([0.62, 0.70, 0.80], np.float32)  # linear sky colours
_ZENITH = np.array([0.13, 0.26, 0.62], np.float32)
_LUT_SIZE = 4096


def _srgb_lut() -> F32:
    """Linear ``[0, 1]`` in ``_LUT_SIZE`` steps -> sRGB-encoded 8-bit value (+0.5 to round)."""
    x = np.linspace(0.0, 1.0, _LUT_SIZE)
    srgb = np.where(x <= 0.0031308, 12.92 * x, 1.055 * x ** (1 / 2.4) - 0.055)
    return (np.clip(srgb * 255.0, 0, 255) + 0.5).astype(np.float32)


_SRGB_LUT = _srgb_lut()


def vignette(model: CameraModel) -> F32:
    """``(H * W,) float32`` natural vignetting ``cos^4`` of the ray angle, softened."""
    return np.asarray(0.55 + 0.45 * model.z.astype(np.float32) ** 4, np.float32)


def sky_color(directions: F32) -> F32:
    """Linear sky radiance ``(N, 3)`` from the horizon to the zenith."""
    up = np.sqrt(np.clip(directions[:, 2], 0.0, 1.0))[:, None]
    return np.asarray(_HORIZON * (1.0 - up) + _ZENITH * up, np.float32)


def shading(view: View, surfaces: Surfaces, lit: Bool | None) -> F32:
    """``(N,) float32`` irradiance of each hit: sky plus direct sun where lit."""
    n = view.hits.normal
    direct = surfaces.direct_sun(n, lit)
    return np.asarray(SKY_IRRADIANCE * (0.6 + 0.4 * n[:, 2]) + SUN_IRRADIANCE * direct, np.float32)


def render_rgb(
    view: View,
    model: CameraModel,
    surfaces: Surfaces,
    *,
    lit: Bool | None,
    config: CameraConfig,
    vignetting: F32,
    noise: F32,
) -> U8:
    """``(H, W, 3) uint8`` RGB image of ``view``; ``noise (H * W * 3,)`` is N(0, 1)."""
    hits = view.hits
    tri = hits.triangle
    caster, materials = surfaces.caster, surfaces.materials
    mat = caster.material[tri]
    gain = 1.0 + materials.texture_amp[mat] * value_noise(
        view.points, materials.texture_inv_scale[mat]
    )
    gain *= shading(view, surfaces, lit)
    gain *= vignetting * np.float32(config.exposure * (_LUT_SIZE - 1))
    radiance = caster.albedo[tri] * gain[:, None]
    sky = np.flatnonzero(~hits.hit)
    if sky.size:
        scale = (vignetting[sky] * np.float32(config.exposure * (_LUT_SIZE - 1)))[:, None]
        radiance[sky] = sky_color(view.directions[sky]) * scale
    idx = radiance.astype(np.int32).ravel()
    np.clip(idx, 0, _LUT_SIZE - 1, out=idx)
    value = _SRGB_LUT[idx]
    if config.noise_std > 0:
        value += noise * np.float32(config.noise_std)
    np.clip(value, 0.0, 255.0, out=value)
    h, w = model.shape
    return np.asarray(value.astype(np.uint8).reshape(h, w, 3))


def render_depth(
    view: View,
    model: CameraModel,
    config: CameraConfig,
    noise: F32,
    rng: np.random.Generator,
) -> U16:
    """``(H, W) uint16`` aligned depth in millimetres (0 = no data).

    Depth is the optical-axis distance ``z = distance * ray_z`` seen through a stereo
    matcher: the disparity ``f B / z`` gets Gaussian noise ``sigma_d`` (``noise (H * W,)``
    is N(0, 1)) and is quantized to ``depth_subpixel`` pixels, so the depth error grows as
    ``z^2 sigma_d / (f B)`` and far depths fall on discrete steps, as a D455's do. Holes
    where nothing was hit, outside ``[depth_min_m, depth_max_m]`` and at random
    (``depth_dropout_prob``).
    """
    z = np.where(view.hits.hit, view.hits.distance * model.z, 0.0).astype(np.float32)
    # stereo: disparity d = f B / z gets the matcher's noise and its sub-pixel quantization
    fb = np.float32(model.intrinsics.fx * config.depth_baseline_m)
    ok = (z >= config.depth_min_m) & (z <= config.depth_max_m)
    disparity = fb / np.where(ok, z, np.float32(1.0))
    disparity += noise * np.float32(config.depth_disparity_noise_px)
    if config.depth_subpixel > 0:
        step = np.float32(config.depth_subpixel)
        disparity = np.round(disparity / step) * step
    ok &= disparity > 0
    noisy = fb / np.where(ok, disparity, np.float32(1.0))
    n = z.shape[0]
    if config.depth_dropout_prob > 0:
        ok &= rng.random(n, dtype=np.float32) >= config.depth_dropout_prob
    mm = np.where(ok, np.clip(np.round(noisy * 1000.0), 0, 65535), 0).astype(np.uint16)
    return mm.reshape(model.shape)
