"""The paper's method and semfuse's defaults side by side: Table II's fused rows.

Processes one flight twice, with semfuse's defaults and with ``--preset paper`` (no
occlusion test, the paper's clustering sentence read literally; ``pipeline/presets.py``),
scores both runs with ``semfuse evaluate`` against the flight's annotated map and prints
the fused source's row of Table II for each (all points and inside the camera's field of
view). Any other ``semfuse process`` option goes to both runs after ``--``.

    PYTHONPATH=. python scripts/compare_paper.py sample_logs/urban_flight.mcap --models sim
    make compare-paper
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
from pathlib import Path

from semfuse_cli.evaluation import FUSED_SOURCE, EvaluationReport, evaluate_run

ROOT = Path(__file__).resolve().parents[1]
SAMPLE = ROOT / "sample_logs" / "urban_flight.mcap"
METHODS: dict[str, list[str]] = {"semfuse": [], "paper": ["--preset", "paper"]}


def run_both(
    log: Path, ground_truth: Path, work: Path, extra: list[str]
) -> dict[str, EvaluationReport]:
    """Process and evaluate ``log`` once per method; returns the reports by method."""
    reports: dict[str, EvaluationReport] = {}
    for method, flags in METHODS.items():
        out = work / method
        cmd = [sys.executable, "-m", "semfuse_cli", "process", str(log), "-o", str(out)]
        done = subprocess.run([*cmd, "-q", "--no-videos", *flags, *extra], check=False)
        if done.returncode != 0:
            raise SystemExit(f"semfuse process ({method}) failed with exit {done.returncode}")
        reports[method] = evaluate_run(out, ground_truth)
    return reports


def table(reports: dict[str, EvaluationReport]) -> list[str]:
    """Markdown rows: per method and subset, the paper classes' IoU (%) and their mean."""
    first = next(iter(reports.values()))
    names = list(first.paper_classes)
    ids = [first.class_names.index(n) for n in names]
    rows = [
        "| method | points | " + " | ".join(names) + " | mean | mIoU (all classes) |",
        "|---|---|" + "---:|" * (len(names) + 2),
    ]
    for method, report in reports.items():
        fused = next(s for s in report.sources if s.name == FUSED_SOURCE)
        for label, subset in (("all", fused.all_points), ("camera FoV", fused.in_fov)):
            if subset is None:
                continue
            s = subset.scores
            cells = [f"{100 * float(s.iou[i]):.1f}" for i in ids]
            cells += [f"{100 * s.paper_miou:.1f}", f"{100 * s.miou:.1f}"]
            rows.append(f"| {method} | {label} | " + " | ".join(cells) + " |")
    return rows


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("log", type=Path, nargs="?", default=SAMPLE)
    parser.add_argument("--ground-truth", type=Path, help="default: the .ply beside the log")
    parser.add_argument("--models", default="sim", help="bundled model set (default: sim)")
    args, extra = parser.parse_known_args()
    extra = [a for a in extra if a != "--"] + ["--models", args.models]
    ground_truth = args.ground_truth or args.log.with_suffix(".ply")
    with tempfile.TemporaryDirectory() as tmp:
        reports = run_both(args.log, ground_truth, Path(tmp), extra)
    print(f"{args.log.name}, models {args.models}, against {ground_truth.name}\n")
    print("\n".join(table(reports)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
