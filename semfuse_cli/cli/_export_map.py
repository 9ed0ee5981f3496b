"""``semfuse export map`` and ``semfuse export objects`` (registered on the ``export``
group in ``cli/__init__.py``)."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from semfuse_cli.cli._evaluate import open_run
from semfuse_cli.cli._output import Output, Quiet, Verbose

_Run = Annotated[Path, typer.Argument(help="The run folder of `semfuse process`.")]
_Overwrite = Annotated[bool, typer.Option("--overwrite", help="Replace an existing output file.")]
_Horizon = Annotated[
    str,
    typer.Option(help="long (every scan) or short (the last n scans); not for npz."),
]
_Log = Annotated[
    Path | None,
    typer.Option(
        "--log",
        help="The log with the GNSS fixes (sensor_msgs/NavSatFix) for WGS84 coordinates; "
        "default: the run's log.",
    ),
]


def _check_choice(option: str, value: str, choices: tuple[str, ...]) -> None:
    from semfuse_cli.pipeline.errors import PipelineError

    if value not in choices:
        raise PipelineError(f"{option} must be {' or '.join(choices)}, got {value!r}.")


def export_map_command(
    run: _Run,
    out: Annotated[Path, typer.Option("-o", "--out", help="Output file.")],
    fmt: Annotated[
        str,
        typer.Option(
            "--format",
            help="ply (one vertex per voxel), npz (lossless, semfuse's), npz-plain (plain "
            "numpy arrays), las or laz (ASPRS classification codes).",
        ),
    ] = "ply",
    horizon: _Horizon = "long",
    position: Annotated[
        str, typer.Option(help="PLY vertex position: center (voxel centre) or mean.")
    ] = "center",
    log: _Log = None,
    overwrite: _Overwrite = False,
    verbose: Verbose = 0,
    quiet: Quiet = False,
) -> None:
    """Export the semantic voxel map of a run: PLY, semfuse's lossless npz, a plain npz
    (numpy alone reads it; WGS84 when the log has GNSS), or LAS/LAZ for GIS tools.

    A run whose map spilled to tiles is read tile by tile. The output goes outside any run
    folder; an existing file is replaced only with --overwrite. See docs/export.md.

    Examples:

      semfuse export map runs/flight --format ply -o flight_map.ply

      semfuse export map runs/flight --format npz-plain -o flight_map.npz

      semfuse export map runs/flight --format laz -o flight_map.laz

      semfuse export map runs/flight --format ply --horizon short -o recent.ply
    """
    from semfuse_cli.export import check_export_target
    from semfuse_cli.export.map_export import MAP_FORMATS, export_map
    from semfuse_cli.taxonomy import load_taxonomy

    _check_choice("--format", fmt, MAP_FORMATS)
    _check_choice("--horizon", horizon, ("long", "short"))
    _check_choice("--position", position, ("center", "mean"))
    open_run(run, "export map")
    target = check_export_target(out, overwrite=overwrite)
    done = export_map(
        run,
        target,
        fmt=fmt,
        taxonomy=load_taxonomy(),
        horizon=horizon,  # type: ignore[arg-type]
        position=position,  # type: ignore[arg-type]
        log=log,
    )
    output = Output.of(verbose, quiet)
    what = f" ({done.voxels} voxels, {done.horizon} horizon)" if done.voxels is not None else ""
    output.info(f"wrote {done.path}{what}")
    if done.note:
        output.detail(done.note)


def export_objects_command(
    run: _Run,
    out: Annotated[Path, typer.Option("-o", "--out", help="The .geojson file to write.")],
    classes: Annotated[
        str,
        typer.Option("--classes", help="Comma-separated fused classes to cluster."),
    ] = "person,car",
    min_voxels: Annotated[
        int, typer.Option("--min-voxels", help="Smallest object, in voxels.", min=1)
    ] = 10,
    horizon: _Horizon = "long",
    log: _Log = None,
    overwrite: _Overwrite = False,
    verbose: Verbose = 0,
    quiet: Quiet = False,
) -> None:
    """Cluster the map's voxels of some classes (persons and cars) into objects and write
    them as GeoJSON: centre, size, class probability, first and last seen. Coordinates are
    in the map frame, or WGS84 when the log has GNSS fixes (sensor_msgs/NavSatFix).

    Objects are the connected groups of voxels of one class (touching at a face, edge or
    corner). See docs/export.md.

    Examples:

      semfuse export objects runs/flight -o persons.geojson

      semfuse export objects runs/flight --classes person -o persons.geojson --overwrite
    """
    from semfuse_cli.export import check_export_target
    from semfuse_cli.export.map_export import export_objects
    from semfuse_cli.taxonomy import load_taxonomy

    _check_choice("--horizon", horizon, ("long", "short"))
    names = [c.strip() for c in classes.split(",") if c.strip()]
    open_run(run, "export objects")
    target = check_export_target(out, overwrite=overwrite)
    done = export_objects(
        run,
        target,
        taxonomy=load_taxonomy(),
        classes=names,
        min_voxels=min_voxels,
        horizon=horizon,  # type: ignore[arg-type]
        log=log,
    )
    counts = ", ".join(f"{n} {name}" for name, n in done.counts.items())
    Output.of(verbose, quiet).info(f"wrote {done.path} ({counts}; {done.note})")
