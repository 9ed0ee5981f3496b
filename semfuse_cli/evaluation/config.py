"""Settings of the evaluation (paper Sec. IV-B, Table II)."""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

from semfuse_cli.evaluation.errors import EvaluationConfigError

#: The classes of the paper's Table II, as fused class names.
PAPER_CLASSES: tuple[str, ...] = (
    "building",
    "road",
    "vegetation",
    "person",
    "bicycle",
    "car",
    "other_object",
)


@dataclass(frozen=True, slots=True)
class EvaluationConfig:
    """How a run is scored against the annotated map.

    Attributes:
        distance_edges_m: inner edges of the distance bins in metres, strictly increasing
            and > 0: ``(10, 20, 40)`` gives the bins 0-10, 10-20, 20-40 and 40+ m.
            Distances are the clouds' ``range`` property.
        paper_classes: fused class names averaged into the "paper" mIoU (Table II's
            building, road, vegetation, person, bike, car, object).
    """

    distance_edges_m: tuple[float, ...] = (10.0, 20.0, 40.0)
    paper_classes: tuple[str, ...] = PAPER_CLASSES

    def __post_init__(self) -> None:
        edges = tuple(self.distance_edges_m)
        if not all(
            isinstance(e, int | float) and not isinstance(e, bool) and math.isfinite(e)
            for e in edges
        ):
            raise EvaluationConfigError(
                f"evaluation.distance_edges_m must be finite numbers of metres, got {edges!r}."
            )
        if any(e <= 0 for e in edges) or any(b <= a for a, b in itertools.pairwise(edges)):
            raise EvaluationConfigError(
                "evaluation.distance_edges_m must be > 0 and strictly increasing (inner bin "
                f"edges, e.g. [10, 20, 40]), got {list(edges)}."
            )
        if not self.paper_classes or not all(isinstance(n, str) for n in self.paper_classes):
            raise EvaluationConfigError(
                "evaluation.paper_classes must be a non-empty list of fused class names, got "
                f"{self.paper_classes!r}."
            )
        if len(set(self.paper_classes)) != len(self.paper_classes):
            raise EvaluationConfigError(
                f"evaluation.paper_classes repeats a class: {list(self.paper_classes)}."
            )
        object.__setattr__(self, "distance_edges_m", tuple(float(e) for e in edges))
        object.__setattr__(self, "paper_classes", tuple(self.paper_classes))
