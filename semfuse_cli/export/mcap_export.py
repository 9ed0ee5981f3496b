"""``semfuse export mcap``: a finished run folder as one semantic MCAP for Foxglove.

Reads the run back (:mod:`~semfuse_cli.export.run_contents`) and writes it, in stamp order,
with :class:`~semfuse_cli.export.semantic_mcap.SemanticMcapWriter`: the extrinsics first,
then clouds, poses, video frames and detections as they happened, then the whole trajectory
and the final map.

Example::

    summary = export_mcap("runs/flight", "flight_semantic.mcap", taxonomy=load_taxonomy())
    summary.messages
"""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from semfuse_cli.export import run_contents
from semfuse_cli.export.semantic_mcap import SemanticMcapWriter
from semfuse_cli.taxonomy import Taxonomy

#: LiDAR fields a cloud keeps (``output.cloud_fields``) that the MCAP carries along.
CLOUD_FIELDS = ("intensity", "time", "ring")
_UNLABELED = 255


@dataclass(slots=True)
class McapExportSummary:
    """What an export wrote: the file, message counts by kind, the map's voxels."""

    path: Path
    messages: int = 0
    counts: Counter[str] = field(default_factory=Counter)
    map_voxels: int = 0


def export_mcap(
    run_dir: str | Path,
    out: str | Path,
    *,
    taxonomy: Taxonomy,
    scores: bool = False,
) -> McapExportSummary:
    """Write the run folder ``run_dir`` as a semantic MCAP at ``out`` (atomically).

    Args:
        run_dir: a finished ``semfuse process`` run folder.
        out: the ``.mcap`` file.
        taxonomy: the fused class set (names and colours).
        scores: carry each cloud's ``score_<class>`` fields (when the clouds have them).

    Raises:
        RunFolderError: ``run_dir`` is not a run folder.
        ExportError: a file of the run cannot be read, or ``out`` cannot be written.
    """
    contents = run_contents.RunContents(run_dir)
    summary = McapExportSummary(Path(out))
    meta = {"run": str(contents.root), "log": contents.log_name}
    with SemanticMcapWriter(
        out, class_names=taxonomy.names, colors=taxonomy.colors, metadata=meta
    ) as writer:
        start = int(contents.report.get("input", {}).get("start_ns") or 0)
        writer.static_transforms(start, contents.static_transforms())
        last, frame = start, "map"
        for item in run_contents.timeline(contents):
            last = max(last, item.stamp_ns)
            if isinstance(item, run_contents.CloudItem):
                frame = item.frame_id
                _cloud(writer, item, scores=scores)
            elif isinstance(item, run_contents.PoseItem):
                writer.pose(item.pose)
            elif isinstance(item, run_contents.DetectionItem):
                writer.detections(item.camera, item.detections)
            elif isinstance(item, run_contents.ImageItem):
                writer.image(item.video, item.stamp_ns, item.frame_id, item.rgb)
            summary.counts[type(item).__name__] += 1
        track = contents.trajectory()
        if track is not None:
            writer.trajectory(track.frame_id, track.stamps_ns, track.poses)
            frame = track.frame_id
        snapshot = contents.map_points()
        if snapshot is not None:
            writer.voxel_map(last, frame, snapshot)
            summary.map_voxels = snapshot.num_voxels
    summary.messages = writer.messages
    return summary


def _cloud(writer: SemanticMcapWriter, item: run_contents.CloudItem, *, scores: bool) -> None:
    cloud = item.cloud
    n = cloud.num_points
    labels = cloud.labels if cloud.labels is not None else np.full(n, _UNLABELED, np.uint8)
    entropy = cloud.extra.get("entropy")
    same_classes = len(cloud.class_names) == len(writer.class_names)
    writer.cloud(
        item.stamp_ns,
        item.frame_id,
        cloud.xyz,
        labels,
        np.zeros(n, np.float32) if entropy is None else entropy.astype(np.float32),
        scores=cloud.scores if scores and same_classes else None,
        fields={name: cloud.extra[name] for name in CLOUD_FIELDS if name in cloud.extra},
    )
