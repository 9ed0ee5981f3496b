"""The warm start (ONNX weights into the torch network), the export, and a tiny training
run."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from numpy.typing import NDArray

pytest.importorskip("torch")

import onnxruntime as ort
import torch
from adapt_testdata import H, W, tiny_manifest, tiny_torch_net
from models_testdata import conv1x1_graph

from semfuse_cli.adaptation.dataset import RangeSpec, TrainingSet
from semfuse_cli.adaptation.errors import AdaptationError
from semfuse_cli.adaptation.export import export_onnx
from semfuse_cli.adaptation.net import LidarNet, freeze_batchnorm, load_onnx_weights
from semfuse_cli.adaptation.train import (
    TrainOptions,
    augment,
    class_weights,
    fine_tune,
    sample_weights,
)
from semfuse_cli.models.catalog import bundled_manifest

__all__ = ["tiny_manifest"]  # the fixture
BUNDLED = bundled_manifest("lidar_segmentation", "sim").parent / "model.onnx"


def _ort_logits(path: Path, x: NDArray[np.float32]) -> NDArray[np.float32]:
    session = ort.InferenceSession(str(path), providers=["CPUExecutionProvider"])
    out: NDArray[np.float32] = session.run(None, {"range_image": x})[0]
    return out


def test_the_bundled_model_loads_into_the_torch_network_exactly() -> None:
    net = LidarNet(15)
    assert load_onnx_weights(net, BUNDLED, (1, 5, 64, 512)) == 19
    x = np.random.default_rng(0).normal(0, 1, (1, 5, 64, 512)).astype(np.float32)
    with torch.no_grad():
        got = net.eval()(torch.from_numpy(x)).numpy()
    want = _ort_logits(BUNDLED, x)
    assert np.max(np.abs(got - want)) < 1e-4 * max(1.0, float(np.abs(want).max()))


def test_folded_batchnorm_becomes_the_identity_plus_bias(tiny_manifest: Path) -> None:
    manifest = tiny_manifest  # a net with non-trivial BatchNorm statistics
    net = LidarNet(15)
    load_onnx_weights(net, manifest.parent / "model.onnx", (1, 5, H, W))
    bn = net.stem[1]
    assert isinstance(bn, torch.nn.BatchNorm2d)
    assert bn.running_mean is not None and bn.running_var is not None
    assert bool(torch.all(bn.running_mean == 0))
    assert torch.allclose(bn.running_var + bn.eps, torch.ones(16))
    assert bool(torch.all(bn.weight == 1))
    x = np.random.default_rng(1).normal(0, 1, (2, 5, H, W)).astype(np.float32)
    # train mode with frozen BatchNorm is still the loaded function (no batch statistics)
    net.train()
    freeze_batchnorm(net)
    with torch.no_grad():
        got = net(torch.from_numpy(x)).numpy()
    want = np.concatenate(
        [_ort_logits(manifest.parent / "model.onnx", x[i : i + 1]) for i in range(2)]
    )
    assert np.max(np.abs(got - want)) < 1e-4


def test_a_graph_of_another_architecture_is_refused(tmp_path: Path) -> None:
    onnx = conv1x1_graph(
        tmp_path / "m.onnx", np.ones((15, 5), np.float32), np.zeros(15, np.float32), H, W
    )
    with pytest.raises(AdaptationError, match="has 1 Conv nodes, the LiDAR network 19"):
        load_onnx_weights(LidarNet(15), onnx, (1, 5, H, W))


def test_a_conv_of_another_shape_is_refused() -> None:
    with pytest.raises(
        AdaptationError, match=r"weight shape \(16, 5, 3, 3\).*expects \(16, 4, 3, 3\)"
    ):
        load_onnx_weights(LidarNet(15, in_ch=4), BUNDLED, (1, 4, 64, 512))


def test_the_exported_model_agrees_with_torch(tiny_manifest: Path) -> None:
    net = tiny_torch_net()  # the network tiny_base exported
    x = np.random.default_rng(2).normal(0, 1, (1, 5, H, W)).astype(np.float32)
    with torch.no_grad():
        want = net(torch.from_numpy(x)).numpy()
    got = _ort_logits(tiny_manifest.parent / "model.onnx", x)
    assert np.max(np.abs(got - want)) < 1e-4


def test_an_export_that_disagrees_is_an_error(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    class Drifting(LidarNet):
        calls = 0

        def forward(self, x: torch.Tensor) -> torch.Tensor:
            Drifting.calls += 1  # traced once, then run for the check with an offset
            out: torch.Tensor = super().forward(x)
            return out + (1.0 if Drifting.calls > 1 else 0.0)

    with pytest.raises(
        AdaptationError, match=r"differs from the network by .*a bug in semfuse adapt"
    ):
        export_onnx(Drifting(15), (1, 5, H, W), tmp_path / "m.onnx")


def test_class_weights_are_inverse_sqrt_shares_of_mean_one() -> None:
    pixels = np.array([900, 100, 0] + [0] * 12, np.int64)
    w = class_weights(pixels)
    assert w[2] == 0 and w[0] / w[1] == pytest.approx(1 / 3)
    assert (pixels / pixels.sum() * w).sum() == pytest.approx(1.0)


def test_images_with_rare_classes_are_drawn_more_often() -> None:
    pixels = np.zeros((3, 15), np.int64)
    pixels[:, 0] = 1000
    pixels[1, 9] = 20  # 20 person pixels: person is rare (< 2 %)
    p = sample_weights(pixels, TrainOptions(rare_boost=4.0))
    assert p == pytest.approx([1 / 6, 4 / 6, 1 / 6])


def test_rotation_turns_xy_with_the_columns() -> None:
    x = np.zeros((1, 5, 2, 8), np.float32)
    az = np.pi * (1 - 2 * (np.arange(8) + 0.5) / 8)  # each column's azimuth
    x[0, 1], x[0, 2] = np.cos(az), np.sin(az)
    y = np.tile(np.arange(8, dtype=np.uint8), (1, 2, 1))
    valid = np.ones((1, 2, 8), bool)
    rng = np.random.default_rng(0)
    xr, yr, _ = augment(x, y, valid, rng, TrainOptions(mirror=False))
    # after any roll, every column still holds a point at its own azimuth
    assert np.allclose(xr[0, 1, 0], np.cos(az), atol=1e-5)
    assert np.allclose(xr[0, 2, 0], np.sin(az), atol=1e-5)
    assert sorted(yr[0, 0].tolist()) == list(range(8))


@pytest.mark.slow
def test_a_tiny_training_run_lowers_its_loss(tmp_path: Path) -> None:
    rng = np.random.default_rng(0)
    data = TrainingSet(tmp_path / "set", 4, RangeSpec(H, W), 15)
    n, k = 4, 5
    x = rng.normal(0, 1, (n, k, H, W)).astype(np.float32)
    y = np.where(x[:, 3] > 0, 0, 2).astype(np.uint8)  # the label is the sign of z
    y[:, :2] = 255
    data._x[:] = x
    data._valid[:] = True
    data._y[:] = y
    data._pixels[:] = [np.bincount(y[i][y[i] < 15], minlength=15) for i in range(n)]
    data.size = data.num_scans = n
    torch.manual_seed(0)
    net = LidarNet(15)
    mean, std = np.zeros((n, k), np.float32), np.ones((n, k), np.float32)
    result = fine_tune(
        net, data, mean, std, options=TrainOptions(epochs=4, batch=2, lr=5e-3, rotate=False)
    )
    losses = [e.loss for e in result.curve]
    assert len(losses) == 4 and losses == sorted(losses, reverse=True)
    assert losses[-1] < 0.8 * losses[0]
    assert result.last_epoch_counts.sum() > 0  # counted in the last epoch
    data.close()
    assert not (tmp_path / "set").exists()
