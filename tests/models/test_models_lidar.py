"""LiDAR segmentation end to end: 5-channel input, normalization, the paper's adapted
z / intensity statistics, and scores for every point of the scan."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from models_testdata import conv1x1_graph, organized_scan, write_manifest

from semfuse_cli.models import (
    ChannelStatisticsAccumulator,
    DecoderError,
    LidarSegmentationModel,
    ModelError,
    Normalization,
    build_range_image,
    channel_statistics,
    load_lidar_segmentation_model,
    range_image_tensor,
)
from semfuse_cli.taxonomy import load_taxonomy

TAX = load_taxonomy()
BUILDING, ROAD = TAX.id_of("building"), TAX.id_of("road")
MEAN = (10.0, 0.0, 0.0, -1.0, 0.5)
STD = (10.0, 10.0, 10.0, 2.0, 0.25)


def _model(tmp_path: Path, pool: int = 1) -> LidarSegmentationModel:
    # logits (z', -z'): p(building) = sigmoid(2 z') with z' the normalized z
    weights = np.zeros((2, 5), np.float32)
    weights[0, 3], weights[1, 3] = 1.0, -1.0
    conv1x1_graph(tmp_path / "salsa.onnx", weights, np.zeros(2, np.float32), 4, 8, pool=pool)
    write_manifest(
        tmp_path / "salsa.yaml",
        f"""\
        role: lidar_segmentation
        input:
          width: 8
          height: 4
          mean: {list(MEAN)}
          std: {list(STD)}
          adapt_normalization: true
        label_map: {{0: building, 1: road}}
        """,
    )
    return load_lidar_segmentation_model(tmp_path / "salsa.onnx")


def _sigmoid(x: np.ndarray | float) -> np.ndarray:
    return np.asarray(1.0 / (1.0 + np.exp(-np.asarray(x, dtype=np.float64))))


def test_tensor_channels_normalization_and_empty_pixels() -> None:
    valid = np.ones((8, 16), bool)
    valid[0, 0] = False
    image = build_range_image(organized_scan(np.full((8, 16), 10.0), valid), 4, 8)
    tensor = range_image_tensor(
        image, Normalization(("range", "x", "y", "z", "intensity"), MEAN, STD)
    )
    assert tensor.shape == (5, 4, 8) and tensor.dtype == np.float32
    np.testing.assert_allclose(tensor[0, 1:], 0.0, atol=1e-5)  # range 10 m, mean 10
    np.testing.assert_allclose(tensor[3], (image.xyz[..., 2] + 1.0) / 2.0 * image.valid, rtol=1e-5)
    np.testing.assert_allclose(tensor[4, 0, 1], (image.intensity[0, 1] - 0.5) / 0.25)
    assert np.all(tensor[:, 0, 0] == 0.0)  # the empty pixel


def test_predict_gives_every_point_a_probability_vector(tmp_path: Path) -> None:
    model = _model(tmp_path)
    valid = np.ones((8, 16), bool)
    valid[5, 3] = False
    scan = organized_scan(np.random.default_rng(2).uniform(2, 30, (8, 16)), valid)
    scores = model.predict(scan)
    assert scores.shape == (128, TAX.num_classes) and scores.dtype == np.float32
    np.testing.assert_allclose(scores.sum(axis=1), 1.0, rtol=1e-5)
    np.testing.assert_allclose(scores[5 * 16 + 3], 1 / TAX.num_classes)  # the invalid point
    # a point the range image shows: p(building) = sigmoid(2 (z + 1) / 2)
    z = scan.xyz[2 * 16 + 4, 2]
    assert scores[2 * 16 + 4, BUILDING] == pytest.approx(_sigmoid(z + 1.0), rel=1e-5)
    assert scores[2 * 16 + 4, ROAD] == pytest.approx(_sigmoid(-(z + 1.0)), rel=1e-5)


def test_range_image_planes_hold_the_same_probabilities(tmp_path: Path) -> None:
    """The class planes (the raw source's argmax input) are the (h, w, C) scores, class
    major: the two model classes mapped into the 15 fused ones, normalized alike."""
    from semfuse_cli.fusion._scores import plane_labels

    model = _model(tmp_path)
    scan = organized_scan(np.random.default_rng(5).uniform(2, 30, (8, 16)), np.ones((8, 16), bool))
    image = model.range_image(scan)
    scores = model.predict_range_image(image)
    planes = model.predict_range_image_planes(image)
    assert planes.shape == (TAX.num_classes, image.height * image.width)
    np.testing.assert_array_equal(planes.T.reshape(scores.shape), scores)
    labels = plane_labels(planes)
    np.testing.assert_array_equal(labels, scores.reshape(-1, TAX.num_classes).argmax(axis=1))
    assert set(labels.tolist()) <= {BUILDING, ROAD}
    # Two model classes summed into 15 fused ones: the ranking planes are the probabilities.
    np.testing.assert_array_equal(model.predict_range_image_ranking(image), planes)


def test_adapted_normalization_replaces_z_and_intensity_statistics(tmp_path: Path) -> None:
    model = _model(tmp_path)
    rng = np.random.default_rng(3)
    scans = [organized_scan(rng.uniform(2, 30, (8, 16))) for _ in range(3)]
    stats = model.statistics(scans)
    images = [model.range_image(s) for s in scans]
    z = np.concatenate([im.xyz[..., 2][im.valid] for im in images])
    intensity = np.concatenate([im.intensity[im.valid] for im in images])
    assert stats.count == z.size == 3 * 32
    adapted = model.adapted(stats)
    norm = adapted.normalization
    assert norm.mean[3] == pytest.approx(z.mean()) and norm.std[3] == pytest.approx(z.std())
    assert norm.mean[4] == pytest.approx(intensity.mean()) and norm.std[4] == pytest.approx(
        intensity.std()
    )
    assert norm.mean[:3] == MEAN[:3] and norm.std[:3] == STD[:3]  # range, x, y keep training values
    assert model.normalization.mean == MEAN  # the original model is unchanged
    assert adapted.session is model.session
    expected = _sigmoid(2 * (scans[0].xyz[0, 2] - z.mean()) / z.std())
    assert adapted.predict(scans[0])[0, BUILDING] == pytest.approx(expected, rel=1e-5)


def test_statistics_accumulate_exactly_across_scans() -> None:
    rng = np.random.default_rng(4)
    images = [
        build_range_image(organized_scan(rng.uniform(1, 80, (8, 16))), 4, 8) for _ in range(4)
    ]
    acc = ChannelStatisticsAccumulator()
    for image in images:
        acc.add(image)
    stats = acc.result()
    stacked = np.concatenate([im.range[im.valid] for im in images])
    assert stats.mean[0] == pytest.approx(stacked.mean(dtype=np.float64), rel=1e-12)
    assert stats.std[0] == pytest.approx(stacked.std(dtype=np.float64), rel=1e-6)
    np.testing.assert_allclose(channel_statistics(images).mean, stats.mean)


def test_lidar_errors(tmp_path: Path) -> None:
    empty = build_range_image(organized_scan(np.full((8, 16), 10.0), np.zeros((8, 16), bool)), 4, 8)
    with pytest.raises(ModelError, match="no valid points"):
        channel_statistics([empty])
    norm = Normalization(("range", "z"), (0.0, 0.0), (1.0, 1.0))
    with pytest.raises(ModelError, match="cannot adapt channel 'intensity'"):
        norm.adapted(
            channel_statistics([build_range_image(organized_scan(np.full((8, 16), 5.0)), 4, 8)])
        )
    model = _model(tmp_path, pool=2)  # outputs 2 x 4 scores for a 4 x 8 range image
    with pytest.raises(DecoderError, match="one score vector per input pixel"):
        model.predict(organized_scan(np.full((8, 16), 10.0)))
