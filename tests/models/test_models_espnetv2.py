"""The real set's default segmenter, ESPNetv2: its bundled ONNX through its manifest on
the Cityscapes sample, and the architecture in scripts/espnetv2 against EdgeNets' weights
and the export."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest

from semfuse_cli.cli import main
from semfuse_cli.frames import ImageFrame
from semfuse_cli.models import BUNDLED_DIR, SegmentationModel, load_model
from semfuse_cli.models.preprocess import prepare_image
from semfuse_cli.taxonomy import load_taxonomy

ESPNET = BUNDLED_DIR / "real" / "rgb_segmentation"
SHARED_MODELS = Path(__file__).resolve().parents[3] / "shared" / "models"
WEIGHTS = SHARED_MODELS / "espnetv2_s_2.0_city_1024x512.pth"
needs_shared = pytest.mark.skipif(not SHARED_MODELS.is_dir(), reason=f"{SHARED_MODELS} is absent")


@pytest.fixture(scope="module")
def segmenter() -> SegmentationModel:
    model = load_model(ESPNET / "manifest.yaml")
    assert isinstance(model, SegmentationModel)
    return model


def test_the_bundled_graph_gives_twenty_logits_at_half_resolution(
    segmenter: SegmentationModel,
) -> None:
    assert ESPNET.joinpath("model.onnx").stat().st_size <= 5_000_000
    assert [(o.name, tuple(o.shape)) for o in segmenter.session.outputs] == [
        ("logits", (1, 20, 120, 216))
    ]
    # 19 trainIds as the cityscapes label map maps them, then void -> unlabeled
    lut = np.asarray(load_taxonomy().label_map("cityscapes").lut)
    mapping = segmenter.class_mapping.lut_for(20)
    np.testing.assert_array_equal(mapping[:19], lut)
    assert mapping[19] == load_taxonomy().unlabeled_id
    # a 16:9 frame at the 424 px working width fills the 432 x 240 input but for 4 columns
    frame = ImageFrame(0, "camera", np.zeros((238, 424, 3), np.uint8), "rgb8", "rgb8")
    geometry = prepare_image(frame, segmenter.spec).geometry
    assert (geometry.pad_left, geometry.pad_top) == (2, 0)


@needs_shared
def test_espnetv2_agrees_with_the_cityscapes_reference(segmenter: SegmentationModel) -> None:
    from espnetv2.evaluate import cityscapes_agreement

    own, fused = cityscapes_agreement(segmenter, SHARED_MODELS)
    assert own >= 0.90 and fused >= 0.90


def test_models_check_and_predict_take_the_manifest(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    image = tmp_path / "street.png"
    pixels = np.random.default_rng(0).integers(0, 256, (238, 424, 3), dtype=np.uint8)
    cv2.imwrite(str(image), pixels[..., ::-1])
    manifest = str(ESPNET / "manifest.yaml")
    with pytest.raises(SystemExit) as done:
        main(["models", "predict", manifest, str(image), "-o", str(tmp_path / "out.png")])
    assert done.value.code == 0
    drawn = cv2.imread(str(tmp_path / "out.png"))
    assert drawn is not None and drawn.shape[1] == 424 and drawn.shape[0] > 238  # + legend
    assert "espnetv2_cityscapes (image_segmentation) on" in capsys.readouterr().out
    with pytest.raises(SystemExit) as done:
        main(["models", "check", manifest, "--runs", "1"])
    assert done.value.code == 0
    out = capsys.readouterr().out
    assert "logits: [1, 20, 120, 216]" in out
    assert "result: scores [240, 432, 15]" in out


def test_the_pooling_matches_pytorchs_adaptive_pooling() -> None:
    torch = pytest.importorskip("torch")
    from espnetv2.net import adaptive_avg_pool

    gen = torch.Generator().manual_seed(0)
    # equal bins on a stride (2x), equal bins off it (1.5x), unequal bins (0.1x, odd sizes)
    for shape, size in [((32, 64), (16, 32)), ((54, 96), (36, 64)), ((27, 48), (5, 5))]:
        x = torch.randn(1, 4, *shape, generator=gen)
        want = torch.nn.functional.adaptive_avg_pool2d(x, size)
        torch.testing.assert_close(adaptive_avg_pool(x, size), want, atol=1e-6, rtol=0)


@pytest.mark.skipif(not WEIGHTS.is_file(), reason=f"{WEIGHTS} is absent")
def test_the_architecture_loads_edgenets_weights_and_equals_the_bundled_graph(
    segmenter: SegmentationModel,
) -> None:
    torch = pytest.importorskip("torch")
    from espnetv2.net import ESPNetv2Seg, for_export

    net = ESPNetv2Seg().eval()
    net.load_state_dict(torch.load(WEIGHTS, map_location="cpu"), strict=True)
    x = torch.randn(1, 3, 240, 432, generator=torch.Generator().manual_seed(1))
    with torch.no_grad():
        want = net(x)
        # the export's PReLU rewrite gives the same values
        torch.testing.assert_close(for_export(net)(x), want, atol=0, rtol=0)
    got = segmenter.run(x.numpy())["logits"]
    np.testing.assert_allclose(got, want.numpy(), atol=2e-3, rtol=0)
