"""The campaign's results: one row per category on stdout, every case in JSON."""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from faults.runner import Outcome

COLUMNS = (
    ("category", 13),
    ("cases", 5),
    ("skipped", 7),
    ("tracebacks", 10),
    ("bad exit", 8),
    ("no err line", 11),
    ("half-written", 12),
    ("lost", 4),
    ("wrong", 5),
    ("memory", 6),
    ("max RSS +MB", 11),
    ("wall s", 7),
)


def _row(category: str, outcomes: Sequence[Outcome]) -> list[str]:
    ran = [o for o in outcomes if o.skipped is None]
    deltas = [o.rss_delta_mb for o in ran if o.rss_delta_mb is not None]

    def count(failure: str) -> str:
        return str(sum(failure in o.failures for o in ran))

    return [
        category,
        str(len(outcomes)),
        str(len(outcomes) - len(ran)),
        count("traceback"),
        count("exit"),
        count("error-line"),
        count("half-written"),
        count("lost"),
        count("wrong"),
        count("memory"),
        f"{max(deltas):+.0f}" if deltas else "-",
        f"{sum(o.wall_s for o in ran):.1f}",
    ]


def table(outcomes: Sequence[Outcome]) -> str:
    """Per category: cases, skipped, and how many fail each criterion; the largest peak-RSS
    difference from a normal run; the commands' wall time."""
    categories: dict[str, list[Outcome]] = {}
    for o in outcomes:
        categories.setdefault(o.category, []).append(o)
    rows = [_row(c, os) for c, os in categories.items()]
    rows.append(_row("all", outcomes))
    widths = [max(w, *(len(r[i]) for r in rows)) for i, (_, w) in enumerate(COLUMNS)]
    lines = ["  ".join(name.rjust(w) for (name, _), w in zip(COLUMNS, widths, strict=True))]
    lines.append("  ".join("-" * w for w in widths))
    for r in rows:
        if r[0] == "all":
            lines.append("  ".join("-" * w for w in widths))
        lines.append("  ".join(v.rjust(w) for v, w in zip(r, widths, strict=True)))
    return "\n".join(lines)


def failures(outcomes: Sequence[Outcome]) -> str:
    """One line per failing case: its id, the criteria it fails and why."""
    lines = []
    for o in outcomes:
        if not o.failures:
            continue
        why = [*o.bad_exit, *o.wrong, *o.half_written, *(f"lost {x}" for x in o.lost)]
        if "traceback" in o.failures:
            why.append("traceback")
        if "error-line" in o.failures:
            why.append("stderr does not end in one 'semfuse: error:' line")
        if "memory" in o.failures and o.rss_delta_mb is not None:
            capped = any(s.memory_capped for s in o.steps)
            cap = " (killed at the memory cap)" if capped else ""
            why.append(f"peak RSS {o.rss_delta_mb:+.0f} MB over a normal run{cap}")
        lines.append(f"{o.id} [{', '.join(o.failures)}]: {'; '.join(why)}")
    return "\n".join(lines)


def to_json(outcomes: Sequence[Outcome], extra: dict[str, Any]) -> str:
    """Every case with every step (stdout and stderr cut to their last 4000 characters)."""

    def case(o: Outcome) -> dict[str, Any]:
        data = dataclasses.asdict(o)
        for s in data["steps"]:
            s["stdout"], s["stderr"] = s["stdout"][-4000:], s["stderr"][-4000:]
        data["exit_code"] = o.code
        return data

    return json.dumps({**extra, "cases": [case(o) for o in outcomes]}, indent=1)


def write_json(path: Path, outcomes: Sequence[Outcome], extra: dict[str, Any]) -> None:
    path.write_text(to_json(outcomes, extra) + "\n", encoding="utf-8")
