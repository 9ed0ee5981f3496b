"""NMS with the settings a decoder's context (or a manifest's postprocess) carries."""

from __future__ import annotations

import dataclasses

import numpy as np

from semfuse_cli.models.decoding import DecodeContext
from semfuse_cli.models.nms import nms


def test_nms_follows_the_context_settings() -> None:
    boxes = np.array(
        [[0, 0, 10, 10], [1, 1, 11, 11], [20, 20, 30, 30], [0, 0, 10, 10]], dtype=np.float32
    )
    scores = np.array([0.9, 0.8, 0.7, 0.6], dtype=np.float32)
    class_ids = np.array([0, 0, 0, 1], dtype=np.int64)
    context = DecodeContext("detection", 64, 64, 2, nms_iou_threshold=0.5)
    # Box 1 overlaps box 0 with IoU 81/119; box 3 is box 0 again, of another class.
    assert nms(boxes, scores, class_ids, settings=context).tolist() == [0, 2, 3]
    agnostic = dataclasses.replace(context, class_agnostic_nms=True)
    assert nms(boxes, scores, class_ids, settings=agnostic).tolist() == [0, 2]
    loose = dataclasses.replace(context, nms_iou_threshold=0.9, max_detections=3)
    assert nms(boxes, scores, class_ids, settings=loose).tolist() == [0, 1, 2]
    assert nms(boxes[:0], scores[:0], class_ids[:0], settings=context).size == 0
