"""``run.json`` of a stitched run from its windows' ``run.json`` files.

Counts, drops and the label histogram add up; the stages' timings add up in calls and
seconds (their percentiles are the windows' weighted by calls, an approximation); ``load``
is the whole run's (wall clock from the first window's start to the last one's end, the
windows' CPU added up, the largest peak memory); ``sync`` and ``lidar_adaptation`` are the
first window's, every window's own are under ``windows``. The status is the worst of the
windows' (failed, then interrupted), with the first failed window's error.
"""

from __future__ import annotations

import copy
from collections.abc import Sequence
from typing import Any

from semfuse_cli import __version__
from semfuse_cli.batch.jobs import FlightResult
from semfuse_cli.pipeline.drops import DropReport, RunFacts, run_problem
from semfuse_cli.pipeline.timing import load_figures

_PERCENTILES = ("p50_ms", "p90_ms", "p99_ms")


def combine_reports(
    by_window: dict[int, dict[str, Any]],
    results: Sequence[FlightResult],
    windows: Sequence[Any],
    outputs: dict[str, Any],
    notes: list[str],
    *,
    wall_s: float,
) -> dict[str, Any]:
    """The stitched ``run.json`` (see the module doc); ``by_window``: the ``run.json`` of
    each window that wrote one, by window index."""
    reports = [by_window[i] for i in sorted(by_window)]
    out: dict[str, Any] = copy.deepcopy(reports[0]) if reports else {"semfuse": __version__}
    if reports:
        out["input"]["window_start_ns"] = reports[0]["input"].get("window_start_ns")
        out["input"]["window_end_ns"] = reports[-1]["input"].get("window_end_ns")
    out["counts"] = _add_up([r.get("counts", {}) for r in reports])
    out["dropped"] = _add_up(
        [r.get("dropped", {"scans_seen": 0, "scans": {}, "frames": {}}) for r in reports]
    ) or {"scans_seen": 0, "scans": {}, "frames": {}}
    out["timing_ms"] = _timings([r.get("timing_ms", {}) for r in reports])
    if reports and "cameras" in reports[0]:
        out["cameras"] = _cameras(reports)
    out["load"] = _load(reports, out["counts"], wall_s)
    out["outputs"] = outputs
    out["completed"] = _completed(reports, outputs)
    seen: dict[str, None] = {}
    for r in reports:
        seen.update(dict.fromkeys(r.get("notes", [])))
    out["notes"] = [*seen, *notes]
    out.update(_ending(results, windows))
    if out["status"] == "complete" and reports:
        problem = flight_problem(out)
        if problem is not None:
            out.update(status="failed", error=problem)
    out["windows"] = [
        _window_entry(r, w, by_window.get(r.index)) for r, w in zip(results, windows, strict=True)
    ]
    return out


def _add_up(items: Sequence[dict[str, Any]]) -> dict[str, Any]:
    """Numbers added key by key, nested dicts alike; other values: the first one."""
    total: dict[str, Any] = {}
    for item in items:
        for key, value in item.items():
            if isinstance(value, dict):
                total[key] = _add_up([total.get(key, {}), value])
            elif isinstance(value, int | float) and not isinstance(value, bool):
                total[key] = total.get(key, 0) + value
            else:
                total.setdefault(key, value)
    return total


def flight_problem(report: dict[str, Any]) -> str | None:
    """Why the stitched flight is a failure though every window ran to its end (the check
    one process makes, on the flight's added-up drops and counts), or None."""
    counts, dropped = report.get("counts", {}), report.get("dropped", {})
    drops = DropReport(
        dropped.get("scans_seen", 0), dropped.get("scans", {}), dropped.get("frames", {})
    )
    points = int(counts.get("valid_points", 0))
    facts = RunFacts(
        scans_stored=int(counts.get("scans", 0)),
        points=points,
        labeled_points=sum(counts.get("fused_labels", {}).values()),
        points_in_fov=int(counts.get("points_in_camera_fov", 0)),
        lidar_model="lidar_segmentation" in report.get("models", {}),
        camera_models=bool(set(report.get("models", {})) - {"lidar_segmentation"}),
    )
    return run_problem(drops, facts)


def _cameras(reports: Sequence[dict[str, Any]]) -> dict[str, Any]:
    """Per camera its topics, its counts added up over the windows and its model timing;
    its image sync diagnostics stay in each window's run.json (they do not add up)."""
    out: dict[str, Any] = {}
    for name, first in reports[0]["cameras"].items():
        parts = [r.get("cameras", {}).get(name, {}) for r in reports]
        entry = {k: v for k, v in first.items() if k not in ("image_sync", "timing_ms")}
        for key in ("cloud", "image_path"):
            if key in first:
                entry[key] = _add_up([p.get(key, {}) for p in parts])
        if "timing_ms" in first:
            entry["timing_ms"] = _timings([p.get("timing_ms", {}) for p in parts])
        out[name] = entry
    return out


def _timings(items: Sequence[dict[str, dict[str, float]]]) -> dict[str, dict[str, float]]:
    out: dict[str, dict[str, float]] = {}
    for stage in dict.fromkeys(k for item in items for k in item):
        parts = [item[stage] for item in items if stage in item]
        count = sum(p["count"] for p in parts)
        entry = {"count": count, "total_s": round(sum(p["total_s"] for p in parts), 4)}
        entry["mean_ms"] = round(1e3 * entry["total_s"] / count, 3) if count else 0.0
        for key in _PERCENTILES:
            weighted = sum(p.get(key, 0.0) * p["count"] for p in parts)
            entry[key] = round(weighted / count, 3) if count else 0.0
        entry["max_ms"] = max(p.get("max_ms", 0.0) for p in parts)
        if all("cpu_total_s" in p for p in parts):
            entry["cpu_total_s"] = round(sum(p["cpu_total_s"] for p in parts), 4)
            entry["cpu_mean_ms"] = round(1e3 * entry["cpu_total_s"] / count, 3) if count else 0.0
        out[stage] = entry
    return out


def _load(
    reports: Sequence[dict[str, Any]], counts: dict[str, Any], wall_s: float
) -> dict[str, Any]:
    cpu = sum(r.get("load", {}).get("cpu_s", 0.0) for r in reports)
    peak = max((r.get("load", {}).get("peak_rss_mib", 0.0) for r in reports), default=0.0)
    outputs = {
        "scans": counts.get("scans", 0),
        "image_frames": counts.get("image_frames_processed", 0),
    }
    return load_figures(wall_s, cpu, peak, outputs) | {"workers": len(reports)}


def _completed(reports: Sequence[dict[str, Any]], outputs: dict[str, Any]) -> dict[str, Any]:
    done = _add_up([r.get("completed", {}) for r in reports])
    map_scans = int(done.get("map_scans", 0))
    scans = int(done.get("scans", 0))
    return {
        "scans": scans,
        "clouds_written": int(outputs.get("clouds", 0)),
        "clouds_missing": int(done.get("clouds_missing", 0)),
        "map_scans": map_scans,
        "map_written": "map" in outputs,
        "map_complete": "map" in outputs and map_scans == scans,
        "videos": sorted(outputs.get("videos", {})),
    }


def _ending(results: Sequence[FlightResult], windows: Sequence[Any]) -> dict[str, Any]:
    failed = next((r for r in results if r.status == "failed"), None)
    if failed is not None:
        window = windows[failed.index]
        span = "-".join("" if t is None else f"{t:g}" for t in window.keep_s) or "all"
        return {
            "status": "failed",
            "interrupted": False,
            "signal": None,
            "error": f"window {failed.index} ({span} s): {failed.error}",
        }
    if any(r.status == "interrupted" for r in results):
        return {"status": "interrupted", "interrupted": True, "error": None}
    return {"status": "complete", "interrupted": False, "signal": None, "error": None}


def _window_entry(result: FlightResult, window: Any, own: dict[str, Any] | None) -> dict[str, Any]:
    return {
        "index": result.index,
        "read_s": list(window.read_s),
        "keep_s": list(window.keep_s),
        "status": result.status,
        "error": result.error,
        "scans": result.scans,
        "wall_s": result.wall_s,
        "cpu_s": result.cpu_s,
        "lidar_adaptation": own.get("lidar_adaptation") if own else None,
    }
