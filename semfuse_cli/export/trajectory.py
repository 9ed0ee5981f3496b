"""The trajectory of a run in the TUM and KITTI text formats (the poses at the scan stamps).

``trajectory_tum.txt``: one pose per line, ``timestamp tx ty tz qx qy qz qw``; the stamp in
seconds since the epoch with 9 decimals (the exact integer nanoseconds), the position in
metres, the rotation as a unit quaternion (x, y, z, w). One leading ``#`` line names the
frames; ``numpy.loadtxt``, evo and the TUM tools skip it.

``trajectory_kitti.txt``: one pose per line, the 12 values of the ``3 x 4`` matrix
``[R | t]`` row by row. KITTI's format has no time column: ``trajectory_times.txt`` holds
one stamp per line (seconds since the epoch, the TUM file's first column), as KITTI's
``times.txt`` does.

Both hold ``T_world_base``: the pose of the odometry's child frame (``base_link``) in its
world frame (``map``), the odometry interpolated at each scan's stamp. Poses are absolute
(the first is not made the identity).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from semfuse_cli._arrays import F64, I64
from semfuse_cli.export.atomic import write_text_atomic
from semfuse_cli.export.errors import ExportInputError
from semfuse_cli.geometry.quaternion import matrix_to_quat
from semfuse_cli.geometry.se3 import transform_from_quat

TUM_FILE = "trajectory_tum.txt"
KITTI_FILE = "trajectory_kitti.txt"
TIMES_FILE = "trajectory_times.txt"
_NS = 1_000_000_000


@dataclass(frozen=True, slots=True, eq=False)
class PoseTrack:
    """Poses at stamps: ``stamps_ns (K,) int64`` increasing, ``poses (K, 4, 4) float64``
    ``T_frame_child``."""

    stamps_ns: I64
    poses: F64
    frame_id: str
    child_frame_id: str

    def __post_init__(self) -> None:
        k = self.stamps_ns.shape[0]
        if self.stamps_ns.ndim != 1 or self.poses.shape != (k, 4, 4):
            raise ExportInputError(
                f"a pose track needs (K,) stamps and (K, 4, 4) poses, got "
                f"{self.stamps_ns.shape} and {self.poses.shape}."
            )

    def __len__(self) -> int:
        return int(self.stamps_ns.shape[0])


def _seconds(stamp_ns: int) -> str:
    sign = "-" if stamp_ns < 0 else ""
    sec, nsec = divmod(abs(int(stamp_ns)), _NS)
    return f"{sign}{sec}.{nsec:09d}"


def tum_text(track: PoseTrack) -> str:
    """The TUM file's text (see the module doc)."""
    quats = matrix_to_quat(track.poses[:, :3, :3]).reshape(-1, 4)
    trans = track.poses[:, :3, 3]
    lines = [f"# timestamp tx ty tz qx qy qz qw: T_{track.frame_id}_{track.child_frame_id}"]
    for stamp, t, q in zip(track.stamps_ns, trans, quats, strict=True):
        lines.append(
            f"{_seconds(int(stamp))} {t[0]:.6f} {t[1]:.6f} {t[2]:.6f} "
            f"{q[0]:.9f} {q[1]:.9f} {q[2]:.9f} {q[3]:.9f}"
        )
    return "\n".join(lines) + "\n"


def kitti_text(track: PoseTrack) -> str:
    """The KITTI file's text: ``3 x 4`` row-major per line."""
    rows = track.poses[:, :3, :4].reshape(-1, 12)
    return "".join(" ".join(f"{v:.9e}" for v in row) + "\n" for row in rows)


def times_text(track: PoseTrack) -> str:
    """One stamp per line, seconds since the epoch (the KITTI file's times)."""
    return "".join(_seconds(int(t)) + "\n" for t in track.stamps_ns)


def write_trajectory(folder: str | Path, track: PoseTrack) -> dict[str, str]:
    """Write the TUM, KITTI and times files into ``folder``, each atomically.

    Returns:
        ``{"tum": name, "kitti": name, "kitti_times": name}`` (names in ``folder``).
    """
    root = Path(folder)
    write_text_atomic(root / TUM_FILE, tum_text(track))
    write_text_atomic(root / KITTI_FILE, kitti_text(track))
    write_text_atomic(root / TIMES_FILE, times_text(track))
    return {"tum": TUM_FILE, "kitti": KITTI_FILE, "kitti_times": TIMES_FILE}


def read_tum(path: str | Path, frame_id: str = "", child_frame_id: str = "") -> PoseTrack:
    """A TUM trajectory file (ours or any other) as a :class:`PoseTrack`.

    Stamps are parsed from the text (not through a float), so the nanoseconds we wrote
    come back exactly.

    Raises:
        ExportInputError: the file is missing or a line is not 8 numbers.
    """
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except OSError as err:
        raise ExportInputError(f"cannot read the trajectory {p}: {err.strerror or err}.") from err
    stamps, values = [], []
    for number, line in enumerate(text.splitlines(), start=1):
        parts = line.split()
        if not parts or parts[0].startswith("#"):
            continue
        try:
            if len(parts) != 8:
                raise ValueError(f"{len(parts)} values")
            stamps.append(_parse_ns(parts[0]))
            values.append([float(v) for v in parts[1:]])
        except ValueError as err:
            raise ExportInputError(
                f"{p}:{number} is not a TUM pose (timestamp tx ty tz qx qy qz qw): {err}."
            ) from err
    arr = np.asarray(values, dtype=np.float64).reshape(-1, 7)
    poses = transform_from_quat(arr[:, :3], arr[:, 3:]).reshape(-1, 4, 4)
    return PoseTrack(np.asarray(stamps, dtype=np.int64), poses, frame_id, child_frame_id)


def _parse_ns(text: str) -> int:
    negative = text.startswith("-")
    whole, _, frac = text.lstrip("+-").partition(".")
    if not whole.isdigit() or (frac and not frac.isdigit()):
        raise ValueError(f"bad timestamp {text!r}")
    ns = int(whole) * _NS + int((frac + "000000000")[:9])
    return -ns if negative else ns
