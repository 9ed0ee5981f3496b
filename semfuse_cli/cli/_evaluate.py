"""``semfuse evaluate`` and ``semfuse export``."""

from __future__ import annotations

import json
from pathlib import Path
from typing import TYPE_CHECKING, Annotated

import typer

from semfuse_cli.cli._output import Output, Quiet, Verbose

if TYPE_CHECKING:
    from semfuse_cli.export import RunFolder

export_app = typer.Typer(
    help=(
        "Export a run's products.\n\n"
        "Examples:\n\n"
        "  semfuse export map runs/flight --format ply -o flight_map.ply\n\n"
        "  semfuse export map runs/flight --format npz -o flight_map.npz\n\n"
        "  semfuse export map runs/flight --horizon short -o last_scans.ply\n\n"
        "  semfuse export map runs/flight --format laz -o flight_map.laz\n\n"
        "  semfuse export objects runs/flight -o persons.geojson\n\n"
        "  semfuse export mcap runs/flight -o flight_semantic.mcap\n\n"
        "  semfuse export rerun runs/flight -o flight.rrd\n\n"
    ),
    no_args_is_help=True,
    rich_markup_mode=None,
)


def default_ground_truth(run_dir: Path) -> Path | None:
    """The annotated map beside the run's log (``<log stem>.ply``, as `simulate` writes)."""
    try:
        report = json.loads((run_dir / "run.json").read_text(encoding="utf-8"))
        log = Path(report["input"]["files"][0])
    except (OSError, ValueError, KeyError, IndexError, TypeError):
        return None
    candidate = log.with_suffix(".ply") if log.suffix else log.parent / f"{log.name}.ply"
    return candidate if candidate.is_file() else None


def open_run(run: Path, command: str) -> RunFolder:
    """The run folder, refused when its run failed or never finished; an interrupted
    run's outputs hold the scans it finished: a warning, and on."""
    from semfuse_cli.export import open_finished_run

    folder, warning = open_finished_run(run, command)
    if warning is not None:
        typer.echo(f"semfuse: warning: {warning}", err=True)
    return folder


def evaluate_command(
    run: Annotated[Path, typer.Argument(help="The run folder of `semfuse process`.")],
    ground_truth: Annotated[
        Path | None,
        typer.Option(
            "--ground-truth",
            "-g",
            help="Annotated map PLY (voxel centres + label; sidecar .yaml with voxel size "
            "and label set). Default: <log stem>.ply beside the processed log.",
        ),
    ] = None,
    voxel_size: Annotated[
        float | None, typer.Option(help="Voxel size of the annotated map in metres.")
    ] = None,
    label_set: Annotated[
        str | None,
        typer.Option(help="Label set of the annotated map: fused or semantickitti."),
    ] = None,
    json_out: Annotated[
        bool, typer.Option("--json", help="Print report.json instead of the table.")
    ] = False,
    verbose: Verbose = 0,
    quiet: Quiet = False,
) -> None:
    """Score a run against an annotated map: Table II per label source (all points and
    inside the camera's field of view), confusion matrix, IoU by distance.

    Writes report.md, report.json and report.png into RUN, adds the evaluation to
    RUN/report.html and prints the table.

    Examples:

      semfuse evaluate runs/urban_flight --ground-truth sample_logs/urban_flight.ply

      semfuse evaluate runs/kitti --ground-truth map.ply --label-set semantickitti
    """
    from semfuse_cli.evaluation import evaluate_run, format_table, write_report
    from semfuse_cli.evaluation.write import report_json
    from semfuse_cli.pipeline.errors import PipelineError

    out = Output.of(verbose, quiet)
    open_run(run, "evaluate")  # a clear error first when RUN is not a finished run
    gt = ground_truth or default_ground_truth(run)
    if gt is None:
        raise PipelineError(
            f"no annotated map given and none found beside the log of {run}; pass "
            "--ground-truth MAP.ply."
        )
    report = evaluate_run(run, gt, voxel_size=voxel_size, label_set=label_set)
    files = write_report(report)
    from semfuse_cli.export.report_html import write_run_report
    from semfuse_cli.taxonomy import load_taxonomy

    write_run_report(run, taxonomy=load_taxonomy())
    if json_out:
        out.result(report_json(report))
        return
    out.detail(f"ground truth: {gt}")
    out.result(format_table(report))
    out.info(f"\nwrote {files.markdown}, {files.json}, {files.chart}")
