"""Per-class IoU outside the cameras' view, from the reports `semfuse evaluate` wrote.

`semfuse evaluate` scores all points and the points inside the cameras' view; the points
outside it are the difference of the two confusion matrices (every point is in one or the
other). This prints one row per (run, source) with the IoU % of every class there, the
paper classes' Mean and the mIoU over all classes, as a markdown table.

Run::

    python scripts/outside_fov_iou.py bundled=runs/f3/report.json \\
        adapted=runs/f3_adapted/report.json --sources lidar,fused
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

import numpy as np

from semfuse_cli.evaluation.confusion import iou_from_counts, mean_iou


def outside_rows(report: dict[str, Any], sources: list[str]) -> list[tuple[str, list[float]]]:
    """``(source, [IoU % per class..., Mean, mIoU])`` outside the view, per named source."""
    names = report["class_names"]
    paper = [names.index(n) for n in report["paper_classes"]]
    rows = []
    for source in report["sources"]:
        if sources and source["name"] not in sources:
            continue
        cm = np.asarray(source["all_points"]["confusion"], np.int64)
        cm = cm - np.asarray(source["in_fov"]["confusion"], np.int64)
        iou = iou_from_counts(cm)
        cells = [*(iou * 100.0), mean_iou(iou, paper) * 100.0, mean_iou(iou) * 100.0]
        rows.append((source["name"], cells))
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("reports", nargs="+", help="NAME=PATH of a report.json")
    parser.add_argument("--sources", default="", help="comma-separated sources (default all)")
    args = parser.parse_args()
    sources = [s for s in args.sources.split(",") if s]
    header: list[str] | None = None
    for item in args.reports:
        name, _, path = item.partition("=")
        report = json.loads(Path(path or name).read_text())
        if header is None:
            header = ["run", "source", *report["class_names"], "Mean", "mIoU(all)"]
            print("| " + " | ".join(header) + " |")
            print("|---|---|" + "---:|" * (len(header) - 2))
        for source, cells in outside_rows(report, sources):
            text = ["-" if np.isnan(v) else f"{v:.1f}" for v in cells]
            print(f"| {name} | {source} | " + " | ".join(text) + " |")


if __name__ == "__main__":
    main()
