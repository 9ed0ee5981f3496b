"""``semfuse adapt``."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any

import typer

from semfuse_cli.cli._output import Output, Quiet, Verbose


def adapt_command(
    runs: Annotated[
        list[Path],
        typer.Argument(help="Run folders of `semfuse process` to learn from.", show_default=False),
    ],
    out: Annotated[Path, typer.Option("-o", "--out", help="Output folder for the model.")],
    base: Annotated[
        Path | None,
        typer.Option(
            "--base", help="LiDAR manifest to start from (default: the sim set's LiDAR model)."
        ),
    ] = None,
    epochs: Annotated[
        int, typer.Option(help="Training epochs (each draws one image per training scan).")
    ] = 10,
    min_confidence: Annotated[
        float,
        typer.Option(
            "--min-confidence",
            help="Pseudo-labels: least 1 - normalized entropy of the fused label where the "
            "LiDAR agrees, least image probability of it where it does not.",
        ),
    ] = 0.7,
    val: Annotated[
        Path | None,
        typer.Option("--val", help="A run not trained on: before/after scores and the prior."),
    ] = None,
    ground_truth: Annotated[
        Path | None,
        typer.Option(
            "--ground-truth",
            "-g",
            help="Annotated map of the --val run (default: <log stem>.ply beside its log).",
        ),
    ] = None,
    batch: Annotated[int, typer.Option(help="Range images per training step.")] = 8,
    threads: Annotated[int, typer.Option(help="torch CPU threads.")] = 1,
    seed: Annotated[int, typer.Option(help="Seed of the sampling and augmentation.")] = 0,
    overwrite: Annotated[
        bool,
        typer.Option("--overwrite", help="Replace an earlier semfuse adapt output in -o."),
    ] = False,
    verbose: Verbose = 0,
    quiet: Quiet = False,
) -> None:
    """Train the LiDAR network on your own flights (label propagation).

    The fused labels a camera vouched for become pseudo-labels, the map carries them to the
    points out of the cameras' view, and the LiDAR network is fine-tuned on them. Writes
    model.onnx, manifest.yaml (use it as models.lidar_segmentation) and MODEL_CARD.md into
    -o. Needs the training extra: pip install 'semfuse[train]'.

    Examples:

      semfuse adapt runs/f1 runs/f2 -o my_lidar

      semfuse adapt runs/f1 runs/f2 -o my_lidar --val runs/f3 --ground-truth f3.ply

      semfuse adapt runs/day1_* -o my_lidar --epochs 4 --min-confidence 0.8 --overwrite
    """
    from semfuse_cli.adaptation.errors import require_torch

    require_torch()
    from semfuse_cli.adaptation.adapt import AdaptOptions, adapt

    options = AdaptOptions(
        runs=tuple(runs),
        out=out,
        base=base,
        epochs=epochs,
        min_confidence=min_confidence,
        val=val,
        ground_truth=ground_truth,
        overwrite=overwrite,
        batch=batch,
        threads=threads,
        seed=seed,
    )
    out_ = Output.of(verbose, quiet)
    bars = _Bars(out_.quiet)
    try:
        result = adapt(options, progress=bars.update)
    finally:
        bars.close()
    for note in result.notes:
        typer.echo(f"semfuse: warning: {note}", err=True)
    report = result.report
    out_.result(f"wrote {result.manifest}, {result.out / 'model.onnx'}, {result.card}")
    out_.info(
        f"  {report['training']['scans']} training scans, "
        f"{report['training']['seconds']:.0f} s training, {report['wall_s']:.0f} s in all"
    )
    validation = report["validation"]
    if validation is not None:
        for name, s in validation["sources"].items():
            out_.info(
                f"  {name}: Mean (paper) {_pct(s['all']['paper_miou'])} all points, "
                f"{_pct(s['outside_fov']['paper_miou'])} outside the FoV"
            )
    out_.result(f"  use it: models.lidar_segmentation: {result.manifest}")


def _pct(value: float | None) -> str:
    return "-" if value is None else f"{100 * value:.1f} %"


class _Bars:
    """One tqdm bar per stage (``votes f1``, ``epoch 3/10``, ...), with its ETA."""

    def __init__(self, quiet: bool) -> None:
        self.quiet = quiet
        self.stage: str | None = None
        self.bar: Any = None

    def update(self, stage: str, done: int, total: int) -> None:
        if self.quiet:
            return
        from tqdm import tqdm

        if stage != self.stage or self.bar is None or done < self.bar.n:
            self.close()
            self.stage = stage
            unit = "step" if stage.startswith("epoch") else "scan"
            self.bar = tqdm(
                total=total,
                desc=stage,
                unit=unit,
                dynamic_ncols=True,
                leave=stage.startswith("epoch"),
            )
        self.bar.update(done - self.bar.n)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()
            self.bar = None
