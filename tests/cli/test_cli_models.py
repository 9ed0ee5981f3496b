"""``semfuse models list``, ``check`` and ``predict`` on a tiny segmenter built in the test
and on the bundled sets."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from models_testdata import conv1x1_graph, write_manifest

from semfuse_cli.cli import main
from semfuse_cli.models import BUNDLED_DIR


def _segmenter(folder: Path) -> Path:
    conv1x1_graph(folder / "seg.onnx", np.eye(3, dtype=np.float32), np.zeros(3, np.float32), 8, 16)
    return write_manifest(
        folder / "seg.manifest.yaml",
        """\
        role: image_segmentation
        input: {width: 16, height: 8}
        label_map: {0: road, 1: building, 2: person}
        """,
    )


def _run(args: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str, str]:
    with pytest.raises(SystemExit) as done:
        main(args)
    out = capsys.readouterr()
    return int(done.value.code or 0), out.out, out.err


def test_models_list_and_check(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    _segmenter(tmp_path)
    code, out, err = _run(["models", "list", "--model", str(tmp_path)], capsys)
    assert code == 0, err
    (row,) = [line for line in out.splitlines() if line.startswith("configured")]
    assert row.split()[:7] == ["configured", "image_segmentation", "seg", "16x8", "rgb", "3", "->"]
    # the real set: its four roles and the DeepLab beside its segmentation
    assert [line.split()[0] for line in out.splitlines()[2:11]] == ["real"] * 5 + ["sim"] * 4
    assert "alternative of the real set: --set models.rgb_segmentation=deeplab" in out
    code, out, err = _run(["models", "check", str(tmp_path / "seg.onnx"), "--runs", "2"], capsys)
    assert code == 0, err
    assert "model: seg (image_segmentation)" in out
    assert "result: scores [8, 16, 15] float32" in out
    assert "inputs:\n  input: [1, 3, 8, 16]" in out


def test_models_check_missing_manifest(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    conv1x1_graph(
        tmp_path / "bare.onnx", np.eye(3, dtype=np.float32), np.zeros(3, np.float32), 8, 16
    )
    code, _, err = _run(["models", "check", str(tmp_path / "bare.onnx")], capsys)
    assert code == 2
    assert err.startswith("semfuse: error:") and "has no manifest beside it" in err
    assert len(err.strip().splitlines()) == 1


def test_models_list_details_show_the_mapping(capsys: pytest.CaptureFixture[str]) -> None:
    code, out, _ = _run(["models", "list", "--details"], capsys)
    assert code == 0
    assert "real/detection: yolox_nano_coco" in out
    assert "motorcycle -> bicycle, bus -> truck, truck; dropped (unlabeled): airplane" in out
    assert "real/image_segmentation: deeplab_edgetpu_cityscapes" in out
    assert "rider -> person" in out
    assert "Apache-2.0" in out


def test_models_predict_draws_the_labels(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    import cv2

    manifest = _segmenter(tmp_path)
    image = np.zeros((40, 80, 3), np.uint8)
    image[:, :20, 2] = 255  # BGR red: model class 0, road
    image[:, 20:, 0] = 255  # BGR blue: model class 2, person
    cv2.imwrite(str(tmp_path / "frame.png"), image)
    out_png = tmp_path / "drawn.png"
    code, out, err = _run(
        ["models", "predict", str(manifest), str(tmp_path / "frame.png"), "-o", str(out_png)],
        capsys,
    )
    assert code == 0, err
    assert "person: 75.0 % of pixels" in out and "road: 25.0 % of pixels" in out
    drawn = np.asarray(cv2.imread(str(out_png)))
    assert drawn.shape[1] == 80 and drawn.shape[0] > 40  # the legend below the image


def test_models_predict_errors(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    manifest = _segmenter(tmp_path)
    code, _, err = _run(
        ["models", "predict", str(manifest), str(tmp_path / "none.png"), "-o", "x.png"], capsys
    )
    assert code == 2 and "none.png does not exist" in err
    lidar = BUNDLED_DIR / "sim" / "lidar_segmentation" / "manifest.yaml"
    (tmp_path / "frame.png").write_bytes(b"not an image")
    code, _, err = _run(
        ["models", "predict", str(manifest), str(tmp_path / "frame.png"), "-o", "x.png"], capsys
    )
    assert code == 2 and "is not an image OpenCV can read" in err
    import cv2

    cv2.imwrite(str(tmp_path / "frame.png"), np.zeros((8, 8, 3), np.uint8))
    code, _, err = _run(
        ["models", "predict", str(lidar), str(tmp_path / "frame.png"), "-o", "x.png"], capsys
    )
    assert code == 2 and "is a lidar_segmentation model" in err
    assert not Path("x.png").exists()
