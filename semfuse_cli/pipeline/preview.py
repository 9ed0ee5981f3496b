"""What ``semfuse process`` will do with a log, for ``semfuse info``.

The topic of every role and why (the same :func:`select_topics` a run calls), or the error
a run would stop with.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from semfuse_cli.logs.inspect import LogSummary
from semfuse_cli.logs.records import TopicSummary
from semfuse_cli.pipeline.errors import TopicSelectionError
from semfuse_cli.pipeline.topics import TopicConfig, TopicSelection, select_topics


@dataclass(frozen=True, slots=True)
class ProcessPreview:
    """The topic choice of a run (None when it would stop) and the error it would stop
    with (None when it would go ahead)."""

    selection: TopicSelection | None
    problem: str | None

    def to_dict(self) -> dict[str, Any]:
        return {
            "topics": self.selection.as_dict() if self.selection is not None else None,
            "problem": self.problem,
        }


def preview_process(summary: LogSummary, config: TopicConfig | None = None) -> ProcessPreview:
    """Choose the topics of ``summary``'s log as ``semfuse process`` would."""
    topics = {t.topic: TopicSummary(t.topic, t.type, t.count) for t in summary.topics}
    encodings = {t.topic: t.encoding for t in summary.topics if t.encoding}
    try:
        selection = select_topics(topics, encodings, config)
    except TopicSelectionError as err:
        return ProcessPreview(None, str(err))
    return ProcessPreview(selection, None)


def format_preview(preview: ProcessPreview) -> str:
    """The part of ``semfuse info`` that says what ``process`` will do."""
    lines = ["", "semfuse process would use:"]
    if preview.selection is None:
        lines.append(f"  nothing: it would stop with: {preview.problem}")
        return "\n".join(lines)
    width = max(len(c.key) for c in preview.selection.choices)
    for choice in preview.selection.choices:
        lines.append(f"  {choice.key.ljust(width)}  {choice.topic or '-'}  ({choice.reason})")
    if preview.selection.tf:
        lines.append(f"  {'tf'.ljust(width)}  {', '.join(preview.selection.tf)}")
    left = [s for s in preview.selection.skipped if "no topic in the log" not in s]
    if left:
        lines.append("  not used:")
        lines += [f"    {s}" for s in left]
    return "\n".join(lines)
