"""``semfuse export map`` and ``semfuse export objects``: a run's map in the formats other
tools read, from its npz or, for a run whose map spilled, tile by tile.

=============  =============================================================  ==========
format         content                                                        module
=============  =============================================================  ==========
``ply``        one vertex per voxel, ``score_<class>``, normalized entropy    mapping.ply
``npz``        semfuse's lossless map (continues integrating, merges)         mapping
``npz-plain``  centres, probabilities, labels, class names, frame (numpy)     map_plain
``las``        ASPRS LAS 1.4, standard classification codes, extra bytes      map_las
``laz``        the same, compressed (lazrs)                                   map_las
=============  =============================================================  ==========

Every file goes to a target :func:`~semfuse_cli.export.run_folder.check_export_target`
allowed, through the atomic writer.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from semfuse_cli.export.atomic import copy_file_atomic
from semfuse_cli.export.errors import ExportInputError
from semfuse_cli.export.georef import GeoReference, run_georeference
from semfuse_cli.export.map_las import write_map_las
from semfuse_cli.export.map_plain import write_map_npz_plain
from semfuse_cli.export.map_source import open_run_map
from semfuse_cli.export.objects import (
    class_ids,
    find_objects,
    objects_geojson,
    write_objects_geojson,
)
from semfuse_cli.export.run_contents import RunContents
from semfuse_cli.mapping import MappingError, StoredMap, TiledMap
from semfuse_cli.mapping.config import Horizon
from semfuse_cli.mapping.ply import Position
from semfuse_cli.mapping.stored import NPZ_FILE
from semfuse_cli.mapping.stream import write_map_npz_streamed, write_map_ply_streamed
from semfuse_cli.taxonomy import Taxonomy

MAP_FORMATS = ("ply", "npz", "npz-plain", "las", "laz")


@dataclass(frozen=True, slots=True)
class MapExport:
    """What an export wrote: the file, its voxels (None: the whole lossless map), the
    horizon, and a note on WGS84 coordinates (formats that carry them)."""

    path: Path
    voxels: int | None
    horizon: str | None
    note: str | None = None


def export_map(
    run_dir: str | Path,
    out: Path,
    *,
    fmt: str,
    taxonomy: Taxonomy,
    horizon: Horizon = "long",
    position: Position = "center",
    log: Path | None = None,
) -> MapExport:
    """Write the map of a finished run as ``fmt`` (see the module doc) at ``out``.

    Args:
        log: the log with the GNSS fixes for npz-plain's WGS84 (default: the run's log).

    Raises:
        ExportInputError: an unknown format, no map, a damaged map, a horizon it lacks.
        ExportFileError: the file cannot be written.
    """
    if fmt not in MAP_FORMATS:
        raise ExportInputError(f"--format must be one of {', '.join(MAP_FORMATS)}, got {fmt!r}.")
    contents = RunContents(run_dir)
    source = open_run_map(contents.folder.map_dir)
    try:
        return _write(
            contents, source, out, fmt=fmt, taxonomy=taxonomy, horizon=horizon,
            position=position, log=log,
        )  # fmt: skip
    except MappingError as err:
        raise ExportInputError(f"{contents.root}: {err}") from err
    finally:
        source.close()


def _write(
    contents: RunContents,
    source: StoredMap,
    out: Path,
    *,
    fmt: str,
    taxonomy: Taxonomy,
    horizon: Horizon,
    position: Position,
    log: Path | None,
) -> MapExport:
    names, colors = taxonomy.names, taxonomy.colors
    if fmt == "npz":
        npz = contents.folder.map_path(NPZ_FILE)
        if isinstance(source, TiledMap):
            write_map_npz_streamed(source, out)
        else:  # opening the map checked the file: a damaged map is an error, not a copy
            copy_file_atomic(npz, out)
        return MapExport(out, None, None)
    if fmt == "ply":
        count = write_map_ply_streamed(
            source, out, horizon=horizon, colors=colors, position=position, class_names=names
        )
        return MapExport(out, count, horizon)
    if fmt == "npz-plain":
        geo, note = _georeference(contents, log)
        count = write_map_npz_plain(
            source,
            out,
            class_names=names,
            colors=colors,
            frame=contents.map_frame,
            horizon=horizon,
            geo=geo,
        )
        return MapExport(out, count, horizon, note)
    count = write_map_las(
        source, out, class_names=names, colors=colors, horizon=horizon, compressed=fmt == "laz"
    )
    return MapExport(out, count, horizon)


def _georeference(contents: RunContents, log: Path | None) -> tuple[GeoReference | None, str]:
    return run_georeference(log or contents.log_path, contents.trajectory())


@dataclass(frozen=True, slots=True)
class ObjectsExport:
    """What ``export objects`` wrote: the file, objects per class, the WGS84 note."""

    path: Path
    counts: dict[str, int]
    note: str


def export_objects(
    run_dir: str | Path,
    out: Path,
    *,
    taxonomy: Taxonomy,
    classes: Sequence[str],
    min_voxels: int,
    horizon: Horizon = "long",
    log: Path | None = None,
) -> ObjectsExport:
    """Cluster the run's map into objects of ``classes`` and write them as GeoJSON
    (:mod:`~semfuse_cli.export.objects`), in WGS84 where the log has GNSS fixes.

    Raises:
        ExportInputError: an unknown class, no map, a damaged map, too few GNSS fixes.
        ExportFileError: the file cannot be written.
    """
    ids = class_ids(classes, taxonomy.names)
    contents = RunContents(run_dir)
    source = open_run_map(contents.folder.map_dir)
    try:
        found = find_objects(source, ids, horizon=horizon, min_voxels=min_voxels)
    except MappingError as err:
        raise ExportInputError(f"{contents.root}: {err}") from err
    finally:
        source.close()
    geo, note = _georeference(contents, log)
    collection = objects_geojson(found, taxonomy.names, frame=contents.map_frame, geo=geo)
    write_objects_geojson(out, collection)
    counts = {
        name: sum(o.class_id == i for o in found) for name, i in zip(classes, ids, strict=True)
    }
    return ObjectsExport(out, counts, note)
