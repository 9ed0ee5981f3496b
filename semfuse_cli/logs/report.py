"""Plain-text table of a :class:`LogSummary`."""

from __future__ import annotations

from datetime import UTC, datetime

from semfuse_cli.logs.inspect import LogSummary


def _time(ns: int | None) -> str:
    if ns is None:
        return "-"
    # Sensor clocks (time since power-up) are shown in seconds, epoch times as UTC.
    if ns < 10**17:
        return f"{ns * 1e-9:.3f} s"
    return datetime.fromtimestamp(ns * 1e-9, tz=UTC).strftime("%Y-%m-%d %H:%M:%S.%f")[:-3]


def _num(value: float | None, fmt: str) -> str:
    return "-" if value is None else format(value, fmt)


def _span(first: int | None, last: int | None, origin: int) -> str:
    if first is None or last is None:
        return "-"
    return f"{(first - origin) * 1e-9:.3f}-{(last - origin) * 1e-9:.3f}"


def format_summary(summary: LogSummary) -> str:
    """The table ``semfuse info`` prints."""
    lines = [
        f"log:      {summary.path}",
        f"start:    {_time(summary.start_ns)}",
        f"end:      {_time(summary.end_ns)}",
        f"duration: {summary.duration_s:.3f} s",
        f"messages: {sum(t.count for t in summary.topics)} on {len(summary.topics)} topics",
        "",
    ]
    header = ("topic", "type", "count", "rate Hz", "jitter ms", "time range s", "roles")
    origin = summary.start_ns or 0
    rows = [
        (
            t.topic,
            t.type,
            str(t.count),
            _num(t.rate_hz, ".2f"),
            _num(t.jitter_ms, ".2f"),
            _span(t.first_ns, t.last_ns, origin),
            ",".join(r.value for r in t.roles) or "-",
        )
        for t in summary.topics
    ]
    widths = [max(len(r[i]) for r in [header, *rows]) for i in range(len(header))]
    right = {2, 3, 4}

    def fmt(row: tuple[str, ...]) -> str:
        cells = [
            c.rjust(w) if i in right else c.ljust(w)
            for i, (c, w) in enumerate(zip(row, widths, strict=True))
        ]
        return "  ".join(cells).rstrip()

    lines += [fmt(header), fmt(tuple("-" * w for w in widths)), *map(fmt, rows)]
    gaps = [(t, g) for t in summary.topics for g in t.gaps]
    if gaps:
        lines += ["", f"gaps (intervals longer than 3x a topic's median period): {len(gaps)}"]
        lines += [
            f"  {t.topic}: {g.duration_s:.3f} s from {_time(g.start_ns)} "
            f"(period {_num(t.period_ms, '.1f')} ms)"
            for t, g in gaps[:20]
        ]
        if len(gaps) > 20:
            lines.append(f"  ... and {len(gaps) - 20} more (see --json)")
    if summary.damage:
        lines += ["", f"damaged: read up to the damage ({summary.damage})"]
    return "\n".join(lines)


def mismatch_warnings(summary: LogSummary) -> list[str]:
    """One line per topic whose declared message count differs from the messages read."""
    return [
        f"{m.topic}: the log's index or metadata says {m.declared} messages, {m.read} were "
        "read (a stale metadata.yaml, or a log cut or copied by hand); the messages read "
        "are what semfuse uses"
        for m in summary.mismatches
    ]
