"""``report.html``: one self-contained page about a run, no ground truth needed.

Sections: the run in numbers; a top-down picture of the semantic map with the trajectory;
the label shares of the clouds and the map; the stage timings in the style of the paper's
Table III; the synchronization histograms; the videos; and, once ``evaluate`` ran, its
Table II and chart. Pictures are inline (base64 PNG, histograms as inline SVG), the videos
are linked relative to the page (``videos/<name>.mp4``), so the page works wherever the run
folder is copied to; it has no script.

``process`` writes it at the end of every run from what it holds in memory; ``evaluate``
writes it again with the evaluation (:func:`write_run_report` reads the run folder).
"""

from __future__ import annotations

import base64
import html
import json
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from semfuse_cli._arrays import U8
from semfuse_cli.export.atomic import write_text_atomic
from semfuse_cli.export.errors import ExportInputError
from semfuse_cli.export.map_source import MapView
from semfuse_cli.export.run_contents import RunContents
from semfuse_cli.export.topdown import render_topdown
from semfuse_cli.export.trajectory import PoseTrack
from semfuse_cli.taxonomy import Taxonomy

REPORT_FILE = "report.html"
EVALUATION_JSON = "report.json"
EVALUATION_CHART = "report.png"
VIDEO_TITLES = {
    "fused_mask": "Fused segmentation (Eq. 4-5)",
    "rgb_segmentation": "RGB segmentation",
    "rgb_detections": "RGB detections",
    "thermal_detections": "Thermal detections",
}
# Table III's columns: (heading, the stage whose timing says the component ran).
_TABLE_III = (
    ("point cloud fusion", "cloud_fusion"),
    ("image fusion", "image_fusion"),
    ("point cloud segm.", "lidar_segmentation"),
    ("thermal dets.", "thermal_detection"),
    ("RGB dets.", "rgb_detection"),
    ("RGB segm.", "rgb_segmentation"),
)

_STYLE = """
body{font:15px/1.45 system-ui,-apple-system,"Segoe UI",sans-serif;margin:0;color:#1d2329;
background:#fafbfc}
main{max-width:1100px;margin:auto;padding:8px 24px 40px}
h1{font-size:26px;margin:18px 0 2px}h2{font-size:19px;margin:30px 0 8px;border-bottom:1px solid
#dde2e6;padding-bottom:3px}.sub{color:#5b6670;margin:0 0 10px}
table{border-collapse:collapse;margin:6px 0 10px;font-variant-numeric:tabular-nums}
th,td{padding:3px 9px;border-bottom:1px solid #e6e9ec;text-align:right}
th:first-child,td:first-child{text-align:left}th{background:#eef1f4;font-weight:600}
.sw{display:inline-block;width:12px;height:12px;border-radius:2px;margin-right:6px;
vertical-align:-1px;border:1px solid #0002}
.bar{display:inline-block;height:10px;background:#4a7fb5;vertical-align:middle}
.grid{display:flex;flex-wrap:wrap;gap:16px}.card{background:#fff;border:1px solid #e1e5e9;
border-radius:6px;padding:10px 12px}
figure{margin:0}figcaption{color:#5b6670;font-size:13px;margin-top:4px}
img.map{max-width:100%;height:auto;border:1px solid #d5dadf;border-radius:4px}
video{max-width:100%;width:480px;background:#000;border-radius:4px}
.legend span{margin-right:14px;white-space:nowrap;font-size:13px}
.kv td{text-align:left}.note{color:#7a4b00}
"""


def build_report_html(
    report: Mapping[str, Any],
    *,
    taxonomy: Taxonomy,
    snapshot: MapView | None = None,
    track: PoseTrack | None = None,
    evaluation: Mapping[str, Any] | None = None,
    evaluation_chart: bytes | None = None,
    run_root: Path | None = None,
) -> str:
    """The page's HTML from a run's ``run.json`` content and its products.

    Args:
        report: the run report (``run.json``).
        taxonomy: class names and colours.
        snapshot: the map's voxels for the top-down picture and the map's label shares.
        track: the poses at the scan stamps.
        evaluation: ``evaluate``'s ``report.json``, when it ran.
        evaluation_chart: its ``report.png`` bytes.
        run_root: the run folder (videos are linked only where their files exist).
    """
    log = str(report.get("input", {}).get("log", "run"))
    parts = [
        "<!doctype html>",
        '<html lang="en"><head><meta charset="utf-8">',
        '<meta name="viewport" content="width=device-width, initial-scale=1">',
        f"<title>semfuse run: {_e(Path(log).name)}</title><style>{_STYLE}</style></head>",
        "<body><main>",
        _header(report),
        _summary(report, snapshot),
        _map_section(snapshot, track, taxonomy),
        _labels_section(report, snapshot, taxonomy),
        _timing_section(report),
        _sync_section(report),
        _videos_section(report, run_root),
        _evaluation_section(evaluation, evaluation_chart),
        _notes_section(report),
        "</main></body></html>",
    ]
    return "\n".join(p for p in parts if p) + "\n"


def write_report_html(path: str | Path, text: str) -> Path:
    """Write the page atomically."""
    return write_text_atomic(path, text)


def write_run_report(run_dir: str | Path, *, taxonomy: Taxonomy) -> Path:
    """(Re)write ``report.html`` of a finished run from its folder: ``run.json``, the map,
    the trajectory and, when ``evaluate`` ran, its ``report.json`` and ``report.png``.

    Raises:
        RunFolderError: not a run folder.
        ExportError: ``run.json`` or a product cannot be read, or the page not written.
    """
    contents = RunContents(run_dir)
    folder = contents.folder
    evaluation = chart = None
    eval_path = folder.file(EVALUATION_JSON)
    if eval_path.is_file():
        try:
            evaluation = json.loads(eval_path.read_text(encoding="utf-8"))
        except (OSError, ValueError) as err:
            raise ExportInputError(f"cannot read the evaluation {eval_path}: {err}.") from err
        chart_path = folder.file(EVALUATION_CHART)
        chart = chart_path.read_bytes() if chart_path.is_file() else None
    text = build_report_html(
        contents.report,
        taxonomy=taxonomy,
        snapshot=contents.map_points(),
        track=contents.trajectory(),
        evaluation=evaluation,
        evaluation_chart=chart,
        run_root=folder.root,
    )
    return write_report_html(folder.file(REPORT_FILE), text)


# ------------------------------------------------------------------------------ parts
def _e(value: object) -> str:
    return html.escape(str(value), quote=True)


def _png_img(rgb: U8, alt: str, css: str = "") -> str:
    ok, buf = cv2.imencode(".png", cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR))
    if not ok:
        raise ExportInputError(f"OpenCV could not encode the {alt} as PNG.")
    return _data_img(buf.tobytes(), rgb.shape[1], rgb.shape[0], alt, css)


def _data_img(png: bytes, width: int, height: int, alt: str, css: str = "") -> str:
    data = base64.b64encode(png).decode("ascii")
    klass = f' class="{css}"' if css else ""
    return (
        f'<img{klass} src="data:image/png;base64,{data}" width="{width}" height="{height}" '
        f'alt="{_e(alt)}">'
    )


def _table(head: Sequence[str], rows: Iterable[Sequence[object]], css: str = "") -> str:
    """A table; the cells are HTML already (escape text with :func:`_e`); no header row
    when ``head`` is empty."""
    klass = f' class="{css}"' if css else ""
    out = [f"<table{klass}>"]
    if head:
        out.append("<tr>" + "".join(f"<th>{_e(h)}</th>" for h in head) + "</tr>")
    for row in rows:
        out.append("<tr>" + "".join(f"<td>{cell}</td>" for cell in row) + "</tr>")
    return "".join(out) + "</table>"


def _num(value: object, digits: int = 1) -> str:
    if value is None:
        return "-"
    if isinstance(value, int):
        return f"{value:,}"
    if isinstance(value, float):
        return f"{value:,.{digits}f}"
    return _e(value)


def _header(report: Mapping[str, Any]) -> str:
    source = report.get("input", {})
    start, end = source.get("start_ns"), source.get("end_ns")
    span = f"{(end - start) / 1e9:.1f} s of log" if start is not None and end else ""
    state = "interrupted" if report.get("interrupted") else "failed" if report.get("error") else ""
    bits = [
        _e(source.get("log", "")),
        span,
        f"semfuse {_e(report.get('semfuse', ''))}",
        _e(report.get("finished", "")),
    ]
    flag = f' <span class="note">({state})</span>' if state else ""
    return f"<h1>semfuse run report{flag}</h1><p class='sub'>{' · '.join(b for b in bits if b)}</p>"


def _summary(report: Mapping[str, Any], snapshot: MapView | None) -> str:
    counts, load = report.get("counts", {}), report.get("load", {})
    outputs = report.get("outputs", {})
    voxels = outputs.get("map", {}).get("voxels", snapshot.num_voxels if snapshot else None)
    rows = [
        ("scans", _num(counts.get("scans"))),
        ("labeled points", _num(counts.get("valid_points"))),
        ("points in the camera's view", _num(counts.get("points_in_camera_fov"))),
        ("image frames fused", _num(counts.get("image_frames_processed"))),
        ("map voxels", _num(voxels)),
        ("wall time", f"{_num(load.get('wall_s'))} s"),
        (
            "scans/s · frames/s",
            f"{_num(load.get('scans_per_s'), 2)} · {_num(load.get('image_frames_per_s'), 2)}",
        ),
        ("CPU load", f"{_num(load.get('cpu_load_percent'))} % of one core"),
        ("peak memory", f"{_num(load.get('peak_rss_mib'))} MiB"),
    ]
    models = report.get("models", {})
    used = ", ".join(f"{_e(role)}: {_e(Path(str(p)).parent.name)}" for role, p in models.items())
    rows.append(("models", used or "-"))
    return "<h2>The run</h2>" + _table((), rows, "kv")


def _map_section(snapshot: MapView | None, track: PoseTrack | None, taxonomy: Taxonomy) -> str:
    track_xy = track.poses[:, :2, 3] if track is not None and len(track) else None
    picture = render_topdown(snapshot, taxonomy.colors, track_xy)
    if picture is None:
        return "<h2>Semantic map</h2><p>The run has no map and no trajectory (no odometry).</p>"
    what = f"{snapshot.num_voxels:,} voxels of {snapshot.voxel_size:g} m" if snapshot else ""
    horizon = f", {snapshot.horizon} horizon" if snapshot else ""
    caption = (
        f"Top-down view: the label of the highest voxel per pixel ({what}{horizon}); "
        "the trajectory from the green start to the red end. x right, y up."
    )
    present = set(np.unique(snapshot.labels).tolist()) if snapshot is not None else set()
    legend = "".join(
        f'<span><i class="sw" style="background:{_hex(taxonomy.colors[i])}"></i>{_e(name)}</span>'
        for i, name in enumerate(taxonomy.names)
        if i in present
    )
    return (
        "<h2>Semantic map</h2><figure>"
        + _png_img(picture, "top-down view of the semantic map", "map")
        + f"<figcaption>{_e(caption)}</figcaption></figure>"
        + f'<p class="legend">{legend}</p>'
    )


def _hex(color: U8) -> str:
    r, g, b = (int(v) for v in color)
    return f"#{r:02x}{g:02x}{b:02x}"


def _labels_section(report: Mapping[str, Any], snapshot: MapView | None, taxonomy: Taxonomy) -> str:
    points = report.get("counts", {}).get("fused_labels", {}) or {}
    voxels: dict[str, int] = {}
    if snapshot is not None and snapshot.num_voxels:
        found = np.bincount(snapshot.labels, minlength=256)
        voxels = {name: int(found[i]) for i, name in enumerate(taxonomy.names) if found[i]}
    total_p, total_v = sum(points.values()) or 1, sum(voxels.values()) or 1
    rows = []
    for i, name in enumerate(taxonomy.names):
        p, v = int(points.get(name, 0)), voxels.get(name, 0)
        if not p and not v:
            continue
        swatch = f'<i class="sw" style="background:{_hex(taxonomy.colors[i])}"></i>{_e(name)}'
        rows.append((swatch, _share(p, total_p), _num(p), _share(v, total_v), _num(v)))
    if not rows:
        return ""
    head = ("class", "share of points", "points", "share of map voxels", "voxels")
    return "<h2>Label shares</h2>" + _table(head, rows)


def _share(count: int, total: int) -> str:
    share = 100.0 * count / total
    return f'<span class="bar" style="width:{share * 1.6:.1f}px"></span> {share:.1f} %'


def _timing_section(report: Mapping[str, Any]) -> str:
    timing: Mapping[str, Mapping[str, float]] = report.get("timing_ms", {})
    load = report.get("load", {})
    if not timing:
        return ""
    marks = ["&#10003;" if timing.get(stage, {}).get("count") else "-" for _, stage in _TABLE_III]
    fps_image, fps_cloud = load.get("image_frames_per_s"), load.get("scans_per_s")
    table3 = _table(
        [h for h, _ in _TABLE_III] + ["CPU load", "avg. FPS (image)", "avg. FPS (cloud)"],
        [[*marks, f"{_num(load.get('cpu_load_percent'))} %", _num(fps_image), _num(fps_cloud)]],
    )
    wall = float(load.get("wall_s") or 0.0) or 1.0
    stages = sorted(
        timing.items(), key=lambda kv: -float(kv[1].get("cpu_total_s", kv[1]["total_s"]))
    )
    rows = [
        (
            _e(name),
            _num(int(t["count"])),
            _num(t["mean_ms"]),
            _num(t["p90_ms"]),
            _num(t.get("cpu_mean_ms")),
            _num(100.0 * float(t["cpu_total_s"]) / wall) if "cpu_total_s" in t else "-",
            _num(float(t["count"]) / wall),
        )
        for name, t in stages
    ]
    head = ("stage", "calls", "mean ms", "p90 ms", "CPU ms/call", "CPU load %", "calls/s")
    return (
        "<h2>Stage timings</h2>"
        "<p class='sub'>In the style of the paper's Table III: the components that ran, the "
        "run's CPU load (100 % = one core busy) and output rates. Then each stage: wall-clock "
        "latency and its own thread's CPU time.</p>" + table3 + _table(head, rows)
    )


def _sync_section(report: Mapping[str, Any]) -> str:
    cards = []
    for path, diag in report.get("sync", {}).items():
        for pair in diag.get("pairs", []):
            cards.append(_sync_card(path, pair))
    if not cards:
        return ""
    return (
        "<h2>Sensor synchronization</h2><p class='sub'>Target minus reference stamp of the "
        "matched frames, over each pair's tolerance.</p><div class='grid'>"
        + "".join(cards)
        + "</div>"
    )


def _sync_card(path: str, pair: Mapping[str, Any]) -> str:
    counts = [int(c) for c in pair.get("histogram_counts", [])]
    edges = [float(e) / 1e6 for e in pair.get("histogram_edges_ns", [])]
    title = f"{pair.get('reference')} → {pair.get('target')} ({path} path)"
    stats = (
        f"{pair.get('matched', 0)} matched, {pair.get('unmatched', 0)} unmatched, "
        f"worst {float(pair.get('worst_skew_ns') or 0) / 1e6:.1f} ms"
    )
    return (
        f"<div class='card'><b>{_e(title)}</b><br>{_histogram_svg(counts, edges)}"
        f"<br><small>{_e(stats)}</small></div>"
    )


def _histogram_svg(counts: Sequence[int], edges_ms: Sequence[float]) -> str:
    width, height, pad = 300, 110, 18
    if not counts or len(edges_ms) != len(counts) + 1:
        return "<svg width='300' height='20'></svg>"
    top = max(*counts, 1)
    bar_w = (width - 2 * pad) / len(counts)
    bars = []
    for i, c in enumerate(counts):
        h = (height - 2 * pad) * c / top
        x, y = pad + i * bar_w, height - pad - h
        bars.append(
            f"<rect x='{x:.1f}' y='{y:.1f}' width='{bar_w - 1:.1f}' height='{h:.1f}' "
            f"fill='#4a7fb5'><title>{edges_ms[i]:g}..{edges_ms[i + 1]:g} ms: {c}</title></rect>"
        )
    axis = (
        f"<line x1='{pad}' y1='{height - pad}' x2='{width - pad}' y2='{height - pad}' "
        "stroke='#555'/>"
        f"<text x='{pad}' y='{height - 4}' font-size='10'>{edges_ms[0]:g} ms</text>"
        f"<text x='{width / 2:.0f}' y='{height - 4}' font-size='10' text-anchor='middle'>0</text>"
        f"<text x='{width - pad}' y='{height - 4}' font-size='10' text-anchor='end'>"
        f"+{edges_ms[-1]:g} ms</text>"
        f"<text x='{pad}' y='12' font-size='10'>max {top}</text>"
    )
    return (
        f"<svg xmlns='http://www.w3.org/2000/svg' width='{width}' height='{height}' "
        f"role='img' aria-label='histogram'>{''.join(bars)}{axis}</svg>"
    )


def _videos_section(report: Mapping[str, Any], run_root: Path | None) -> str:
    videos = report.get("outputs", {}).get("videos", {}) or {}
    cells = []
    for name in videos:
        relative = f"videos/{name}.mp4"
        if run_root is not None and not (run_root / relative).is_file():
            continue
        title = VIDEO_TITLES.get(name, name)
        cells.append(
            f"<figure class='card'><video controls muted loop playsinline preload='metadata' "
            f"src='{_e(relative)}'></video><figcaption>{_e(title)} "
            f"(<a href='{_e(relative)}'>{_e(relative)}</a>)</figcaption></figure>"
        )
    if not cells:
        return ""
    return "<h2>Videos</h2><div class='grid'>" + "".join(cells) + "</div>"


def _evaluation_section(evaluation: Mapping[str, Any] | None, chart: bytes | None) -> str:
    if not evaluation:
        return ""
    classes = list(evaluation.get("paper_classes", []))
    head = ["source", *classes, "Mean", "mIoU (all)", "points"]
    parts = [
        "<h2>Evaluation</h2>",
        f"<p class='sub'>IoU (%) against {_e(evaluation.get('ground_truth', ''))}: "
        "the paper's Table II per label source.</p>",
    ]
    for key, title in (("all_points", "all points"), ("in_fov", "in the camera's view")):
        rows = []
        for source in evaluation.get("sources", []):
            scores = source.get(key, {})
            iou = scores.get("iou", {})
            cells = [_pct(iou.get(c)) for c in classes]
            evaluated = scores.get("counts", {}).get("evaluated")
            rows.append(
                [
                    _e(source.get("name")),
                    *cells,
                    _pct(scores.get("paper_miou")),
                    _pct(scores.get("miou")),
                    _num(evaluated),
                ]
            )
        parts.append(f"<h3>{_e(title)}</h3>" + _table(head, rows))
    if chart:
        shape = cv2.imdecode(np.frombuffer(chart, np.uint8), cv2.IMREAD_UNCHANGED)
        if shape is not None:
            parts.append(
                _data_img(chart, shape.shape[1], shape.shape[0], "IoU per class and source", "map")
            )
    return "".join(parts)


def _pct(value: object) -> str:
    return "-" if value is None else f"{100.0 * float(str(value)):.1f}"


def _notes_section(report: Mapping[str, Any]) -> str:
    notes = list(report.get("notes", []))
    error = report.get("error")
    files = _output_files(report.get("outputs", {}))
    items = "".join(f"<li>{_e(n)}</li>" for n in notes)
    out = ""
    if error:
        out += f"<p class='note'>Error: {_e(error)}</p>"
    if items:
        out += f"<h2>Notes</h2><ul>{items}</ul>"
    if files:
        out += (
            "<h2>Files</h2><ul>"
            + "".join(f"<li><a href='{_e(f)}'>{_e(f)}</a></li>" for f in files)
            + "</ul>"
        )
    return out


def _output_files(outputs: Mapping[str, Any]) -> list[str]:
    """The run's product files named in ``outputs``, relative to the run folder."""
    found = [
        "run.json",
        "config.yaml",
        *[str(v) for k, v in (outputs.get("trajectory") or {}).items() if k in ("tum", "kitti")],
    ]
    for key in ("mcap", "image_frames"):
        if outputs.get(key):
            found.append(Path(str(outputs[key])).name)
    return found
