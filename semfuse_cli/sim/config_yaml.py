"""The simulator config from a (YAML) mapping: a rig, then sections over it.

``rig`` (default ``default``) picks the starting point (:mod:`~semfuse_cli.sim.rig_presets`);
each section (``scene``, ``lidar``, ...) changes only the keys it names on the rig's record.
``cameras`` is a list that replaces the rig's cameras: an entry whose ``name`` is one of the
rig's cameras starts from that camera, any other from the defaults (topics, frames and mount
follow its name). ``camera`` (one mapping, the form of one-camera configs) changes the rig's
only camera. Unknown keys are errors that list the known ones.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import fields, replace
from typing import Any, TypeVar, cast

from semfuse_cli.sim._checks import choice
from semfuse_cli.sim.config import SECTIONS, SimConfig
from semfuse_cli.sim.errors import SimConfigError
from semfuse_cli.sim.mounts import Extrinsic, PinholeConfig
from semfuse_cli.sim.rig_presets import RIG_NAMES, rig_parts
from semfuse_cli.sim.sensor_config import CameraConfig, renamed

T = TypeVar("T")


def sim_config(data: Mapping[str, Any]) -> SimConfig:
    """Build a :class:`SimConfig` from ``data``; every bad key or value names itself."""
    if not isinstance(data, Mapping):
        raise SimConfigError(f"the sim config must be a mapping, got {type(data).__name__}.")
    top = [f.name for f in fields(SimConfig)]
    for key in data:
        if key not in top and key != "camera":
            raise SimConfigError(
                f"{key} is not a known simulator setting; known: {', '.join([*top, 'camera'])}."
            )
    rig = data.get("rig", "default")
    choice("rig", rig, RIG_NAMES)
    parts = rig_parts(rig)
    base = SimConfig(
        rig=rig,
        platform=parts.platform,
        lidar=parts.lidar,
        cameras=parts.cameras,
        thermal=parts.thermal,
    )
    kwargs: dict[str, Any] = {}
    for key, value in data.items():
        if key in SECTIONS:
            kwargs[key] = _section(getattr(base, key), value, key)
        elif key not in ("camera", "cameras", "rig"):
            kwargs[key] = value
    kwargs["cameras"] = _cameras(data, base.cameras, rig)
    return replace(base, **kwargs)


def _cameras(
    data: Mapping[str, Any], rig_cameras: tuple[CameraConfig, ...], rig: str
) -> tuple[CameraConfig, ...]:
    if "camera" in data and "cameras" in data:
        raise SimConfigError(
            "camera and cameras are both set; use cameras (a list) for several cameras."
        )
    if "camera" in data:
        if len(rig_cameras) != 1:
            names = ", ".join(c.name for c in rig_cameras)
            raise SimConfigError(
                f"camera sets the one camera of a one-camera rig; rig {rig} has "
                f"{len(rig_cameras)} ({names}): list them under cameras, each with its name."
            )
        return (_section(rig_cameras[0], data["camera"], "camera"),)
    if "cameras" not in data:
        return rig_cameras
    raw = data["cameras"]
    if not isinstance(raw, list | tuple) or not raw:
        raise SimConfigError("cameras must be a non-empty list of camera mappings.")
    by_name = {c.name: c for c in rig_cameras}
    out = []
    for i, entry in enumerate(raw):
        if not isinstance(entry, Mapping):
            raise SimConfigError(f"cameras[{i}] must be a mapping, got {type(entry).__name__}.")
        name = entry.get("name", "camera")
        start = by_name.get(name) if isinstance(name, str) else None
        out.append(
            _section(start or CameraConfig(name=name), entry, f"cameras[{i}]", fresh=start is None)
        )
    return tuple(out)


def _tupled(value: Any) -> Any:
    """YAML lists become tuples (the records are hashable and frozen)."""
    if isinstance(value, list):
        return tuple(_tupled(v) for v in value)
    return value


def _section(record: T, data: Any, key: str, *, fresh: bool = False) -> T:
    """``record`` with the keys of ``data`` replaced (a fresh camera's names re-derived)."""
    if not isinstance(data, Mapping):
        raise SimConfigError(f"{key} must be a mapping, got {type(data).__name__}.")
    allowed = [f.name for f in fields(cast(Any, record))]
    values: dict[str, Any] = {}
    for name, raw in data.items():
        if name not in allowed:
            raise SimConfigError(
                f"{key}.{name} is not a known setting; {key} accepts: {', '.join(allowed)}."
            )
        value = raw
        if name == "extrinsics":
            if not isinstance(raw, list | tuple):
                raise SimConfigError(f"{key}.extrinsics must be a list of edges.")
            value = tuple(_extrinsic(v, f"{key}.extrinsics[{i}]") for i, v in enumerate(raw))
        elif name == "intrinsics":
            value = _pinhole(raw, f"{key}.intrinsics")
        values[name] = _tupled(value)
    if isinstance(record, CameraConfig):
        if fresh:
            return cast(T, CameraConfig(**values))
        if values.get("name", record.name) != record.name:
            record = cast(T, renamed(record, values.pop("name")))
    return cast(T, replace(cast(Any, record), **values))


def _extrinsic(data: Any, key: str) -> Extrinsic:
    if isinstance(data, Extrinsic):
        return data
    if not isinstance(data, Mapping) or not {"parent", "child"} <= set(data):
        raise SimConfigError(f"{key} must be a mapping with parent, child, xyz, rpy_deg.")
    return Extrinsic(
        str(data["parent"]),
        str(data["child"]),
        _tupled(list(data.get("xyz", (0.0, 0.0, 0.0)))),
        _tupled(list(data.get("rpy_deg", (0.0, 0.0, 0.0)))),
    )


def _pinhole(data: Any, key: str) -> PinholeConfig:
    if isinstance(data, PinholeConfig):
        return data
    names = [f.name for f in fields(PinholeConfig)]
    if not isinstance(data, Mapping) or set(data) - set(names):
        raise SimConfigError(f"{key} must be a mapping with keys {', '.join(names)}.")
    try:
        return PinholeConfig(**{k: _tupled(v) for k, v in data.items()})
    except TypeError as err:
        raise SimConfigError(f"{key}: {err}.") from err
