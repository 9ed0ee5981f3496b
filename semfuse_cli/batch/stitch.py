"""The run folders of a flight's time windows stitched into one (``process --workers``).

In window order: the clouds are moved in, renumbered after the scans of the windows
before; each video is joined from its parts (:func:`~semfuse_cli.export.concat_videos`);
``image_frames.json`` and the trajectory files are concatenated; meanwhile, on a thread of
its own, the maps are merged in time order (in memory into ``semantic_map.npz`` when no
window spilled, as one process writes it, else tile by tile into ``map/tiles``);
``run.json`` sums the windows' counts and lists each window under ``windows``, and is
written last.
"""

from __future__ import annotations

import json
import os
import time
from collections.abc import Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from semfuse_cli.batch.jobs import FlightResult
from semfuse_cli.batch.merged_map import merge_map_folders
from semfuse_cli.batch.report_merge import combine_reports
from semfuse_cli.errors import SemfuseError
from semfuse_cli.export import (
    FRAME_INDEX_FILE,
    RunFolder,
    copy_file_atomic,
    join_frame_indexes,
    read_tum,
    write_json_atomic,
    write_text_atomic,
)
from semfuse_cli.export.map_source import MapView
from semfuse_cli.export.report_html import REPORT_FILE, build_report_html, write_report_html
from semfuse_cli.export.trajectory import KITTI_FILE, TIMES_FILE, TUM_FILE
from semfuse_cli.export.video_concat import concat_videos
from semfuse_cli.mapping import SemanticVoxelMap, merge_maps
from semfuse_cli.mapping.stored import NPZ_FILE
from semfuse_cli.pipeline.drops import DropReport
from semfuse_cli.pipeline.errors import PipelineError
from semfuse_cli.pipeline.map_output import write_map
from semfuse_cli.pipeline.run import RunSummary
from semfuse_cli.taxonomy import Taxonomy, load_taxonomy


@dataclass(slots=True)
class StitchedRun(RunSummary):
    """A stitched run: what one process's run gives, and the windows' results."""

    windows: list[FlightResult] = field(default_factory=list)


@dataclass(slots=True)
class _Part:
    result: FlightResult
    folder: RunFolder
    report: dict[str, Any]


def stitch_windows(
    results: Sequence[FlightResult],
    windows: Sequence[Any],
    target: Path,
    *,
    logs: Sequence[Path],
    overwrite: bool,
    wall_s: float,
    interrupted: bool,
) -> StitchedRun:
    """Stitch the windows' run folders into ``target`` (see the module doc).

    Raises:
        RunFolderError: ``target`` is refused.
        PipelineError: a window failed (``target`` holds the rest, ``status: failed``).
    """
    tax = load_taxonomy()
    parts = [p for p in (_part(r) for r in results) if p is not None]
    run = RunFolder(target, overwrite=overwrite, inputs=logs)
    outputs: dict[str, Any] = {}
    notes: list[str] = []
    snapshot = _join_parts(parts, run, tax, outputs, notes) if parts else None
    by_window = {p.result.index: p.report for p in parts}
    report = combine_reports(by_window, results, windows, outputs, notes, wall_s=wall_s)
    if interrupted and report["status"] == "complete":
        report["status"], report["interrupted"] = "interrupted", True
    _write_report_html(run, report, snapshot, tax)
    write_json_atomic(run.file("run.json"), report)
    run.release_reserve()
    stitched = StitchedRun(
        run,
        report,
        list(report["notes"]),
        report["status"] == "interrupted",
        DropReport(**report["dropped"]),
        list(results),
    )
    if report["status"] == "failed":
        raise PipelineError(
            f"{report['error']} The run folder {run.root} keeps the other windows' outputs "
            "(run.json: status failed)."
        )
    return stitched


def _join_parts(
    parts: Sequence[_Part],
    run: RunFolder,
    tax: Taxonomy,
    outputs: dict[str, Any],
    notes: list[str],
) -> MapView | None:
    """The windows' config, clouds, videos, indexes, trajectory and maps joined into
    ``run`` (``outputs`` filled, what failed in ``notes``); the merged map's snapshot."""
    snapshot: MapView | None = None
    copy_file_atomic(parts[0].folder.file("config.yaml"), run.file("config.yaml"))
    # The map merge (numpy, mostly without the GIL) on a thread of its own, beside the
    # clouds, videos and indexes: the windows are done, both cores are free.
    with ThreadPoolExecutor(max_workers=1, thread_name_prefix="stitch-map") as pool:
        merging = pool.submit(_merge_maps, parts, run, tax)
        outputs["clouds"] = _move_clouds(parts, run)
        outputs["clouds_dir"] = str(run.clouds_dir)
        for step in (_join_videos, _join_frame_index, _join_trajectory):
            try:
                step(parts, run, outputs)
            except SemfuseError as err:
                notes.append(f"{step.__name__.strip('_').replace('_', ' ')}: {err}")
        try:
            files, snapshot = merging.result()
            if files is not None:
                outputs["map"] = files
        except SemfuseError as err:
            notes.append(f"map not merged: {err}")
    return snapshot


def _part(result: FlightResult) -> _Part | None:
    """A window whose run folder has a run.json (None: it made none)."""
    try:
        folder = RunFolder.open(result.run_folder)
        report = json.loads(folder.file("run.json").read_text(encoding="utf-8"))
    except (SemfuseError, OSError, ValueError):
        return None
    return _Part(result, folder, report)


def _move_clouds(parts: Sequence[_Part], run: RunFolder) -> int:
    """Move every window's clouds in, numbered after the scans of the windows before."""
    offset = moved = 0
    for part in parts:
        for path in sorted(part.folder.clouds_dir.glob("scan_*.ply")):
            _, index, stamp = path.stem.split("_")
            os.replace(path, run.cloud_path(offset + int(index), int(stamp)))
            moved += 1
        offset += int(part.report["counts"]["scans"])
    return moved


def _join_videos(parts: Sequence[_Part], run: RunFolder, outputs: dict[str, Any]) -> None:
    names = sorted({p.name for part in parts for p in part.folder.videos_dir.glob("*.mp4")})
    videos = {}
    for name in names:
        pieces = [part.folder.videos_dir / name for part in parts]
        found = [p for p in pieces if p.is_file()]
        videos[Path(name).stem] = str(concat_videos(found, run.videos_dir / name))
    outputs["videos"] = videos


def _join_frame_index(parts: Sequence[_Part], run: RunFolder, outputs: dict[str, Any]) -> None:
    paths = [p.folder.file(FRAME_INDEX_FILE) for p in parts]
    paths = [p for p in paths if p.is_file()]
    if paths:
        outputs["image_frames"] = str(join_frame_indexes(paths, run.file(FRAME_INDEX_FILE)))


def _join_trajectory(parts: Sequence[_Part], run: RunFolder, outputs: dict[str, Any]) -> None:
    for name in (TUM_FILE, KITTI_FILE, TIMES_FILE):
        texts = [p.folder.file(name) for p in parts if p.folder.file(name).is_file()]
        if not texts:
            return
        lines: list[str] = []
        for i, path in enumerate(texts):
            body = path.read_text(encoding="utf-8").splitlines(keepends=True)
            lines += body if i == 0 else [line for line in body if not line.startswith("#")]
        write_text_atomic(run.file(name), "".join(lines))
    first = parts[0].report.get("outputs", {}).get("trajectory", {})
    poses = sum(p.report.get("outputs", {}).get("trajectory", {}).get("poses", 0) for p in parts)
    outputs["trajectory"] = {
        "tum": TUM_FILE,
        "kitti": KITTI_FILE,
        "kitti_times": TIMES_FILE,
        "frame_id": first.get("frame_id"),
        "child_frame_id": first.get("child_frame_id"),
        "poses": poses,
    }


def _merge_maps(
    parts: Sequence[_Part], run: RunFolder, tax: Taxonomy
) -> tuple[dict[str, Any] | None, MapView | None]:
    """The windows' maps merged in time order: ``run.json``'s ``outputs.map`` (None: no
    window has a map) and the long (else short) snapshot when it stayed in memory, for the
    report."""
    dirs = [p.folder.map_dir for p in parts if "map" in p.report.get("outputs", {})]
    if not dirs:
        return None, None
    if any(not (d / NPZ_FILE).is_file() for d in dirs):  # a window spilled: by tiles
        return merge_map_folders(dirs, run.map_dir, tax.colors, tax.names), None
    merged = SemanticVoxelMap.load_npz(dirs[0] / NPZ_FILE)
    for folder in dirs[1:]:
        merged = merge_maps(merged, SemanticVoxelMap.load_npz(folder / NPZ_FILE))
    return write_map(run, merged, merged.config, tax)  # as a one-process run writes it


def _write_report_html(
    run: RunFolder, report: dict[str, Any], snapshot: MapView | None, tax: Taxonomy
) -> None:
    """``report.html`` of the stitched run (a failure is a note, as in a one-process run)."""
    outputs = report["outputs"]
    outputs["report"] = str(run.file(REPORT_FILE))
    try:
        tum = run.file(TUM_FILE)
        track = read_tum(tum) if tum.is_file() else None
        text = build_report_html(
            report, taxonomy=tax, snapshot=snapshot, track=track, run_root=run.root
        )
        write_report_html(run.file(REPORT_FILE), text)
    except Exception as err:  # the report pictures the run; it must not fail it
        del outputs["report"]
        report["notes"].append(f"report.html: {type(err).__name__}: {err}")
    report["finished"] = time.strftime("%Y-%m-%dT%H:%M:%S%z")
