"""How far two runs of one flight agree: the fused label of every point of the scans both
stored (clouds matched by scan stamp). ``process --workers`` is measured against the
one-process run with it (docs/batch.md). Example::

    agreement = label_agreement("runs/one_process", "runs/two_windows")
    agreement.fraction      # 0.998: share of points with the same label
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from semfuse_cli.export import RunFolder, read_labeled_cloud


@dataclass(frozen=True, slots=True)
class Agreement:
    """Points compared and equal; clouds in both runs, and in one only."""

    points: int
    equal: int
    clouds: int
    only_a: int
    only_b: int

    @property
    def fraction(self) -> float:
        return self.equal / self.points if self.points else 1.0


def label_agreement(run_a: str | Path, run_b: str | Path) -> Agreement:
    """Compare the clouds of two run folders (see the module doc).

    Raises:
        RunFolderError: a path is not a run folder.
        PlyFormatError: a cloud does not read.
    """
    a, b = _by_stamp(run_a), _by_stamp(run_b)
    both = sorted(a.keys() & b.keys())
    points = equal = 0
    for stamp in both:
        la = read_labeled_cloud(a[stamp]).labels
        lb = read_labeled_cloud(b[stamp]).labels
        if la is None or lb is None or la.shape != lb.shape:
            points += max(0 if la is None else la.size, 0 if lb is None else lb.size)
            continue
        points += la.size
        equal += int(np.count_nonzero(la == lb))
    return Agreement(points, equal, len(both), len(a.keys() - b.keys()), len(b.keys() - a.keys()))


def _by_stamp(run: str | Path) -> dict[int, Path]:
    return {int(p.stem.rsplit("_", 1)[1]): p for p in RunFolder.open(run).cloud_files()}
