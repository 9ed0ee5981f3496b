"""``semfuse export mcap`` and ``semfuse export rerun``: a run for the viewers (registered
on the ``export`` group in ``cli/__init__.py``)."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from semfuse_cli.cli._output import Output, Quiet, Verbose

_Run = Annotated[Path, typer.Argument(help="The run folder of `semfuse process`.")]
_Overwrite = Annotated[bool, typer.Option("--overwrite", help="Replace an existing output file.")]


def export_mcap_command(
    run: _Run,
    out: Annotated[Path, typer.Option("-o", "--out", help="The .mcap file to write.")],
    scores: Annotated[
        bool, typer.Option("--scores", help="Carry the per-class scores in the clouds.")
    ] = False,
    overwrite: _Overwrite = False,
    verbose: Verbose = 0,
    quiet: Quiet = False,
) -> None:
    """Write a run as one semantic MCAP for Foxglove (and rosbags, RViz bag players,
    `semfuse info`): labeled clouds (PointCloud2 with label, rgb, entropy), the map, the
    fused images, the detections (Foxglove ImageAnnotations), TF and the trajectory.

    Open it in Foxglove with the layout docs/foxglove_layout.json.

    Examples:

      semfuse export mcap runs/flight -o flight_semantic.mcap

      semfuse export mcap runs/flight -o flight_semantic.mcap --scores --overwrite
    """
    from semfuse_cli.export import check_export_target
    from semfuse_cli.export.mcap_export import export_mcap
    from semfuse_cli.taxonomy import load_taxonomy

    target = check_export_target(out, overwrite=overwrite)
    summary = export_mcap(run, target, taxonomy=load_taxonomy(), scores=scores)
    kinds = ", ".join(f"{n} {k.removesuffix('Item').lower()}s" for k, n in summary.counts.items())
    Output.of(verbose, quiet).info(
        f"wrote {target} ({summary.messages} messages: {kinds or 'nothing'}; "
        f"map of {summary.map_voxels} voxels)"
    )


def export_rerun_command(
    run: _Run,
    out: Annotated[Path, typer.Option("-o", "--out", help="The .rrd file to write.")],
    overwrite: _Overwrite = False,
    verbose: Verbose = 0,
    quiet: Quiet = False,
) -> None:
    """Write a run as a Rerun recording (.rrd): clouds, map, images, detections and the
    trajectory on one timeline. Needs the optional rerun-sdk: pip install 'semfuse[rerun]'.

    Examples:

      semfuse export rerun runs/flight -o flight.rrd

      rerun flight.rrd
    """
    from semfuse_cli.export import check_export_target
    from semfuse_cli.export.rerun_export import export_rerun, import_rerun
    from semfuse_cli.taxonomy import load_taxonomy

    import_rerun()  # the missing package first, before any other check
    target = check_export_target(out, overwrite=overwrite)
    summary = export_rerun(run, target, taxonomy=load_taxonomy())
    total = sum(summary.counts.values())
    Output.of(verbose, quiet).info(
        f"wrote {target} ({total} items; map of {summary.map_voxels} voxels)"
    )
