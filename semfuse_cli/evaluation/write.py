"""Write a report into the run folder: ``report.md``, ``report.json``, ``report.png``."""

from __future__ import annotations

import json
import re
from dataclasses import dataclass
from pathlib import Path

from semfuse_cli.evaluation.chart import render_iou_chart
from semfuse_cli.evaluation.errors import EvaluationError
from semfuse_cli.evaluation.report import EvaluationReport
from semfuse_cli.evaluation.tables import format_markdown
from semfuse_cli.io.atomic import write_bytes_atomic
from semfuse_cli.io.errors import FileWriteError

# A JSON list of numbers only (no nested lists or objects), spread over several lines.
_NUMBER_LIST = re.compile(r"\[\s+([-+\deE.,\s]|null)+?\s*\]")


def report_json(report: EvaluationReport) -> str:
    """``report.json``'s text: indented, with lists of numbers (confusion rows) on one line."""
    text = json.dumps(report.to_dict(), indent=2, allow_nan=False)
    return (
        _NUMBER_LIST.sub(
            lambda m: re.sub(r"\s+", " ", m.group(0)).replace("[ ", "[").replace(" ]", "]"), text
        )
        + "\n"
    )


@dataclass(frozen=True, slots=True)
class ReportFiles:
    """The files :func:`write_report` wrote."""

    markdown: Path
    json: Path
    chart: Path


def write_report(report: EvaluationReport, out_dir: str | Path | None = None) -> ReportFiles:
    """Write ``report.md``, ``report.json`` and the bar chart ``report.png``, each atomically.

    Args:
        report: the evaluation.
        out_dir: target folder; the report's run folder when omitted.

    Raises:
        EvaluationError: no folder given for an in-memory report, or a write failed.
    """
    folder = Path(out_dir) if out_dir is not None else report.run_dir
    if folder is None:
        raise EvaluationError(
            "the report has no run folder (clouds evaluated from memory); pass out_dir."
        )
    files = ReportFiles(folder / "report.md", folder / "report.json", folder / "report.png")
    text = report_json(report)
    _write(files.json, text.encode("utf-8"), "evaluation report (JSON)")
    _write(files.markdown, format_markdown(report).encode("utf-8"), "evaluation report")
    _write(files.chart, render_iou_chart(report), "IoU chart")
    return files


def _write(path: Path, data: bytes, what: str) -> None:
    try:
        write_bytes_atomic(path, data)
    except FileWriteError as err:
        raise EvaluationError(f"the {what} was not written: {err}") from err
