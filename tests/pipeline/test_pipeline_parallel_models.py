"""The image models beside the cloud path: work handed to helper threads is timed as the
caller's, and a prefetched frame's results are computed once and taken from the cache."""

from __future__ import annotations

import threading
import time
from concurrent.futures import ThreadPoolExecutor
from typing import Any

import numpy as np

from semfuse_cli.frames import Detections, ImageFrame
from semfuse_cli.pipeline.perception import Perception
from semfuse_cli.pipeline.timing import StageTimer, helper_map


def _busy(seconds: float) -> float:
    """Spin for ``seconds`` of this thread's CPU time."""
    c0 = time.thread_time()
    while time.thread_time() - c0 < seconds:
        pass
    return seconds


def test_a_stage_that_hands_work_to_helper_threads_counts_their_cpu() -> None:
    timer = StageTimer()
    with ThreadPoolExecutor(2) as helpers, timer.stage("tiles"):
        assert helper_map(helpers, _busy, [0.05, 0.05]) == [0.05, 0.05]
    cpu_ms = timer.summary()["tiles"]["cpu_mean_ms"]
    assert 95.0 <= cpu_ms < 400.0  # both helpers' 50 ms, not the caller's waiting


class _Counting:
    """A stand-in image model that counts its calls and names the threads that made them."""

    def __init__(self, result: Any) -> None:
        self.calls = 0
        self.threads: list[str] = []
        self.result = result

    def predict(self, frame: ImageFrame) -> Any:
        self.calls += 1
        self.threads.append(threading.current_thread().name)
        return self.result


def test_a_prefetched_frame_runs_each_model_once() -> None:
    scores = np.zeros((2, 2, 3), np.float32)
    empty = np.zeros(0, np.float32)
    dets = Detections(0, "camera", np.zeros((0, 4), np.float32), np.zeros(0, np.int32), empty)
    seg, det = _Counting(scores), _Counting(dets)
    perception = Perception(rgb_seg=seg, rgb_det=det)  # type: ignore[arg-type]
    frame = ImageFrame(7, "camera", np.zeros((2, 2, 3), np.uint8), "rgb8", "rgb8")
    with ThreadPoolExecutor(2, thread_name_prefix="models") as pool:
        perception.pool = pool
        perception.prefetch([frame], [])
    # The pool has run both models (leaving the block waits for it); the calls take them.
    assert perception.rgb_scores(frame) is scores
    assert perception.rgb_detections(frame) is dets
    assert (seg.calls, det.calls) == (1, 1)
    assert seg.threads[0].startswith("models") and det.threads[0].startswith("models")
    perception.pool = None
    perception.prefetch([frame], [])  # without a pool: nothing starts early
    assert perception.rgb_scores(frame) is scores and seg.calls == 1
