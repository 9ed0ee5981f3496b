"""Ground truth that cannot score anything is an error, not a table of '-'."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from evaluation_testdata import voxel_centres, write_ply
from numpy.typing import NDArray

from semfuse_cli.evaluation import (
    EvaluationError,
    build_annotated_map,
    evaluate_clouds,
    load_annotated_map,
)
from semfuse_cli.evaluation.clouds import LabeledCloud
from semfuse_cli.taxonomy import load_taxonomy

TAX = load_taxonomy()


def _gt(path: Path, labels: list[int], label_set: str = "fused") -> Path:
    centres = voxel_centres(np.arange(len(labels) * 3).reshape(-1, 3), 0.5)
    fields: dict[str, NDArray[np.generic]] = {
        "x": centres[:, 0],
        "y": centres[:, 1],
        "z": centres[:, 2],
        "label": np.asarray(labels, np.uint16),
    }
    write_ply(path, fields)
    path.with_suffix(".yaml").write_text(f"voxel_size: 0.5\nlabel_set: {label_set}\n")
    return path


def test_labels_outside_the_taxonomy_are_an_error(tmp_path: Path) -> None:
    # SemanticKITTI ids (road 40, building 50, vegetation 70) read as fused ids: no class
    path = _gt(tmp_path / "kitti.ply", [40, 50, 70, 40])
    with pytest.raises(
        EvaluationError,
        match=r"none of its 4 voxels has a label of the taxonomy .*labels 40, 50, 70 read as "
        r"label set 'fused'.*known: fused, .*semantickitti",
    ):
        load_annotated_map(path)
    assert load_annotated_map(path, label_set="semantickitti").num_voxels == 4


def test_a_map_without_voxels_is_an_error(tmp_path: Path) -> None:
    with pytest.raises(EvaluationError, match=r"empty\.ply holds no voxels"):
        load_annotated_map(_gt(tmp_path / "empty.ply", []))


def test_an_unlabeled_map_in_memory_scores_nothing() -> None:
    gt = build_annotated_map(np.zeros((1, 3)) + 0.5, [TAX.unlabeled_id], 1.0, path=Path("gt.ply"))
    cloud = LabeledCloud(
        "c.ply", np.zeros((1, 3), np.float32) + 0.5, {"fused": np.zeros(1, np.uint8)}
    )
    with pytest.raises(EvaluationError, match=r"map gt\.ply has no labelled voxel \(1 voxels"):
        evaluate_clouds([cloud], gt)


def test_a_map_that_does_not_overlap_the_run_is_an_error() -> None:
    gt = build_annotated_map(np.zeros((1, 3)) + 0.5, [TAX.id_of("road")], 1.0, path=Path("gt.ply"))
    far = np.full((3, 3), 500.0, np.float32)  # the run's points, 500 m from every voxel
    cloud = LabeledCloud("c.ply", far, {"fused": np.zeros(3, np.uint8)})
    with pytest.raises(
        EvaluationError, match=r"no point of the 1 clouds lies in a labelled voxel .*3 of 3 points"
    ):
        evaluate_clouds([cloud], gt)
