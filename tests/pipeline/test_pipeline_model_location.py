"""Where a configured model comes from: the set's bundled one, a path, or a bundled
alternative by name (the real set's DeepLab beside its default segmenter)."""

from __future__ import annotations

import pytest

from semfuse_cli.models import BUNDLED_DIR
from semfuse_cli.pipeline.errors import PipelineError
from semfuse_cli.pipeline.perception import model_location


def test_a_bundled_alternative_is_chosen_by_its_name() -> None:
    real = BUNDLED_DIR / "real"
    assert model_location("rgb_segmentation", "bundled", "real") == (
        real / "rgb_segmentation" / "manifest.yaml"
    )
    assert model_location("rgb_segmentation", "deeplab", "real") == (
        real / "rgb_segmentation_deeplab" / "manifest.yaml"
    )
    with pytest.raises(PipelineError, match=r"models.rgb_segmentation: deeplab does not exist"):
        model_location("rgb_segmentation", "deeplab", "sim")  # the sim set has none
    with pytest.raises(PipelineError, match=r"the name of a bundled alternative"):
        model_location("rgb_detection", "nope", "real")
