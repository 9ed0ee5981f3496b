"""Export: labeled PLY clouds, H.264 videos, overlay images and the run folder's files.

Everything written goes through a ``.<name>.partial`` file that is renamed when complete
(:mod:`~semfuse_cli.export.atomic`), so an interrupted run leaves only whole files.

* :func:`write_labeled_cloud` / :func:`read_ply` — per-scan clouds with labels, scores,
  colours, field-of-view flag and per-source labels (binary PLY, numpy, no loops).
* :class:`VideoWriter` — RGB frames to a browser-playable H.264 MP4 (PyAV; imported only
  when a video is opened).
* :mod:`~semfuse_cli.export.overlay` — label colours, blending, detection boxes, legends.
* :class:`RunFolder` — the layout of one run's output folder and overwrite protection.
* :class:`SemanticMcapWriter` / :func:`export_mcap` — the semantic MCAP for Foxglove;
  :func:`export_rerun` — the same for Rerun (optional ``rerun-sdk``).
* :mod:`~semfuse_cli.export.trajectory` — ``trajectory_tum.txt`` and ``trajectory_kitti.txt``.
* :func:`write_run_report` — ``report.html``, one self-contained page about a run.
* :class:`RunContents` — a finished run folder read back for the exports.
* :mod:`~semfuse_cli.export.map_export` — ``export map`` (PLY, npz, plain npz, LAS/LAZ)
  and ``export objects`` (GeoJSON), from the npz or tile by tile; WGS84 from NavSatFix
  (:mod:`~semfuse_cli.export.georef`).
"""

from semfuse_cli.export.atomic import (
    atomic_write,
    copy_file_atomic,
    partial_path,
    write_bytes_atomic,
    write_json_atomic,
    write_text_atomic,
    write_yaml_atomic,
)
from semfuse_cli.export.errors import (
    ExportError,
    ExportFileError,
    ExportInputError,
    PlyFormatError,
    RunFolderError,
    VideoError,
)
from semfuse_cli.export.frame_index import (
    FRAME_INDEX_FILE,
    FrameIndex,
    join_frame_indexes,
    read_frame_index,
)
from semfuse_cli.export.overlay import (
    append_legend,
    blend,
    colorize_labels,
    draw_detections,
    legend,
    scores_to_labels,
    to_display_rgb,
)
from semfuse_cli.export.ply import (
    LabeledCloud,
    PlyElement,
    PlyHeader,
    PlyProperty,
    read_labeled_cloud,
    read_ply,
    read_ply_header,
    write_labeled_cloud,
)
from semfuse_cli.export.run_contents import (
    RunContents,
    best_snapshot,
    load_map_snapshot,
    timeline,
)
from semfuse_cli.export.run_folder import (
    RunFolder,
    RunState,
    check_export_target,
    check_inputs_outside,
    check_output_folder,
    is_run_folder,
    open_finished_run,
    read_marker,
    read_run_state,
    run_folder_of,
)
from semfuse_cli.export.semantic_mcap import SemanticMcapWriter
from semfuse_cli.export.trajectory import PoseTrack, read_tum, write_trajectory
from semfuse_cli.export.video import (
    H264_ENCODERS,
    VideoWriter,
    available_h264_encoders,
    fps_from_stamps,
)
from semfuse_cli.io.page_cache import ReleaseBehind

__all__ = [
    "FRAME_INDEX_FILE",
    "H264_ENCODERS",
    "ExportError",
    "ExportFileError",
    "ExportInputError",
    "FrameIndex",
    "LabeledCloud",
    "PlyElement",
    "PlyFormatError",
    "PlyHeader",
    "PlyProperty",
    "PoseTrack",
    "ReleaseBehind",
    "RunContents",
    "RunFolder",
    "RunFolderError",
    "RunState",
    "SemanticMcapWriter",
    "VideoError",
    "VideoWriter",
    "append_legend",
    "atomic_write",
    "available_h264_encoders",
    "best_snapshot",
    "blend",
    "check_export_target",
    "check_inputs_outside",
    "check_output_folder",
    "colorize_labels",
    "copy_file_atomic",
    "draw_detections",
    "fps_from_stamps",
    "is_run_folder",
    "join_frame_indexes",
    "legend",
    "load_map_snapshot",
    "open_finished_run",
    "partial_path",
    "read_frame_index",
    "read_labeled_cloud",
    "read_marker",
    "read_ply",
    "read_ply_header",
    "read_run_state",
    "read_tum",
    "run_folder_of",
    "scores_to_labels",
    "timeline",
    "to_display_rgb",
    "write_bytes_atomic",
    "write_json_atomic",
    "write_labeled_cloud",
    "write_text_atomic",
    "write_trajectory",
    "write_yaml_atomic",
]
