"""``semfuse models list`` and ``semfuse models check``."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

models_app = typer.Typer(
    help=(
        "Inspect the bundled models and your own ONNX models.\n\n"
        "Examples:\n\n"
        "  semfuse models list\n\n"
        "  semfuse models list --model my_models/\n\n"
        "  semfuse models check my_models/yolov8n.onnx\n\n"
    ),
    no_args_is_help=True,
)


@models_app.command("list")
def list_command(
    model: Annotated[
        list[Path] | None,
        typer.Option(
            "--model", "-m", help="Also list this manifest, .onnx file or folder of models."
        ),
    ] = None,
) -> None:
    """List bundled and configured models with role, classes and input size.

    Examples:

      semfuse models list

      semfuse models list -m my_models/ -m other/segmenter.onnx
    """
    from semfuse_cli.models.catalog import list_models

    rows = list_models(configured=model or ())
    if not rows:
        typer.echo("no models found (none bundled in this install; pass --model PATH)")
        return
    header = ("name", "source", "role", "input", "classes", "manifest")
    table = [
        (
            r.name,
            r.source,
            r.role or "-",
            f"{r.input_width}x{r.input_height} {r.input_channels}" if not r.problem else "-",
            str(len(r.classes)) if not r.problem else "-",
            str(r.manifest_path),
        )
        for r in rows
    ]
    widths = [max(len(row[i]) for row in [header, *table]) for i in range(len(header))]
    for row in [header, tuple("-" * w for w in widths), *table]:
        typer.echo("  ".join(c.ljust(w) for c, w in zip(row, widths, strict=True)).rstrip())
    for r in rows:
        if r.problem:
            typer.echo(f"problem: {r.name}: {r.problem}")


@models_app.command("check")
def check_command(
    path: Annotated[Path, typer.Argument(help="A model manifest (.yaml) or .onnx file.")],
    runs: Annotated[int, typer.Option(min=1, help="Timed runs after warm-up.")] = 10,
) -> None:
    """Load a model through its manifest, run a dummy input, print shapes and latency.

    Examples:

      semfuse models check my_models/yolov8n.onnx

      semfuse models check my_models/deeplab/manifest.yaml --runs 50
    """
    from semfuse_cli.models.catalog import check_model

    report = check_model(path, runs=runs)
    for line in report.lines():
        typer.echo(line)
