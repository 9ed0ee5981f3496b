"""``semfuse models list`` and ``semfuse models check``."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Annotated

import typer

from semfuse_cli.cli._output import Output, Quiet, Verbose

if TYPE_CHECKING:
    from semfuse_cli.models.catalog import ModelSummary

models_app = typer.Typer(
    help=(
        "Inspect the bundled model sets (real, sim) and your own models.\n\n"
        "Examples:\n\n"
        "  semfuse models list\n\n"
        "  semfuse models list --model my_models/\n\n"
        "  semfuse models check my_models/yolov8n.onnx\n\n"
        "  semfuse models predict my_models/yolov8n.yaml street.jpg -o boxes.png\n\n"
    ),
    no_args_is_help=True,
)


@models_app.command("list")
def list_command(
    model: Annotated[
        list[Path] | None,
        typer.Option(
            "--model", "-m", help="Also list this manifest, model file or folder of models."
        ),
    ] = None,
    details: Annotated[
        bool,
        typer.Option(
            "--details", "-d", help="Also print each model's classes, mapping and attribution."
        ),
    ] = False,
    verbose: Verbose = 0,
    quiet: Quiet = False,
) -> None:
    """List the bundled model sets and your own models: role, input, classes, licence.

    The ``real`` set (trained on real sensor data) is the default of ``process``; the
    ``sim`` set (trained on semfuse's simulator) serves simulated flights (--models sim).

    Examples:

      semfuse models list

      semfuse models list --details

      semfuse models list -m my_models/ -m other/segmenter.onnx
    """
    from semfuse_cli.models.catalog import list_models

    out = Output.of(verbose, quiet)
    details = details or out.verbose
    rows = list_models(configured=model or ())
    if not rows:
        typer.echo("no models found (none bundled in this install; pass --model PATH)")
        return
    header = ("set", "role", "name", "input", "classes", "licence", "manifest")
    table = [
        (
            r.model_set or r.source,
            r.role or "-",
            r.name,
            f"{r.input_width}x{r.input_height} {r.input_channels}" if not r.problem else "-",
            f"{len(r.own_classes)} -> {len(r.classes)}" if not r.problem else "-",
            r.license or "-",
            str(r.manifest_path),
        )
        for r in rows
    ]
    widths = [max(len(row[i]) for row in [header, *table]) for i in range(len(header))]
    for row in [header, tuple("-" * w for w in widths), *table]:
        out.result("  ".join(c.ljust(w) for c, w in zip(row, widths, strict=True)).rstrip())
    out.info("classes: the model's own classes -> the fused classes they map to")
    for line in _alternatives(rows):
        out.info(line)
    for r in rows:
        if r.problem:
            typer.echo(f"problem: {r.name}: {r.problem}")
        elif details:
            typer.echo(f"\n{r.model_set or r.source}/{r.role}: {r.name}")
            typer.echo(f"  mapping: {_mapping_text(r.mapping)}")
            if r.attribution:
                typer.echo(f"  attribution: {r.attribution}")


def _alternatives(rows: Sequence[ModelSummary]) -> list[str]:
    """How to choose each bundled alternative (folder ``<role>_<name>`` of a set)."""
    from semfuse_cli.models.catalog import bundled_alternatives
    from semfuse_cli.models.sets import MODEL_SETS
    from semfuse_cli.pipeline.config import MODEL_ROLES

    named = {
        path: (role, name)
        for model_set in MODEL_SETS
        for role in MODEL_ROLES
        for name, path in bundled_alternatives(role, model_set).items()
    }
    return [
        f"alternative of the {r.model_set} set: --set models.{role}={name} ({r.name})"
        for r in rows
        if r.source == "bundled" and r.manifest_path in named
        for role, name in [named[r.manifest_path]]
    ]


def _mapping_text(mapping: tuple[tuple[str, str], ...]) -> str:
    """``own -> fused`` pairs; identity pairs as the name alone, dropped classes counted."""
    kept = [
        own if own == fused else f"{own} -> {fused}"
        for own, fused in mapping
        if fused != "unlabeled"
    ]
    dropped = [own for own, fused in mapping if fused == "unlabeled"]
    text = ", ".join(kept)
    if dropped:
        text += f"; dropped (unlabeled): {', '.join(dropped)}"
    return text


@models_app.command("check")
def check_command(
    path: Annotated[Path, typer.Argument(help="A model manifest (.yaml) or .onnx file.")],
    runs: Annotated[int, typer.Option(min=1, help="Timed runs after warm-up.")] = 10,
    verbose: Verbose = 0,
    quiet: Quiet = False,
) -> None:
    """Load a model through its manifest, run a dummy input, print shapes and latency.

    Examples:

      semfuse models check my_models/yolov8n.onnx

      semfuse models check my_models/deeplab/manifest.yaml --runs 50
    """
    from semfuse_cli.models.catalog import check_model

    out = Output.of(verbose, quiet)
    report = check_model(path, runs=runs)
    for line in report.lines():
        out.result(line)


@models_app.command("predict")
def predict_command(
    manifest: Annotated[Path, typer.Argument(help="An image model's manifest or model file.")],
    image: Annotated[Path, typer.Argument(help="An image file (PNG, JPEG, BMP, TIFF).")],
    out: Annotated[Path, typer.Option("-o", "--out", help="The drawing to write (PNG).")],
    verbose: Verbose = 0,
    quiet: Quiet = False,
) -> None:
    """Run one image model on one image and draw what it found, to check a model before a
    run: fused labels over the image for a segmenter, boxes for a detector.

    Examples:

      semfuse models predict my_models/yolov8n.yaml street.jpg -o street_boxes.png

      semfuse models predict my_models/deeplab/manifest.yaml frame.png -o frame_labels.png
    """
    from semfuse_cli.export.model_preview import predict_image

    said = Output.of(verbose, quiet)
    preview = predict_image(manifest, image, out)
    said.info(f"{preview.model} ({preview.role}) on {image}:")
    for line in preview.lines:
        said.result(f"  {line}")
    said.info(f"drawing: {preview.out}")
