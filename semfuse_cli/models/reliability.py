"""A LiDAR model's per-class reliability prior: how much a prediction is worth on real data.

A network trained on one domain (semfuse's simulator) and run on another (a user's real
sensor) predicts some classes well and others at random. The manifest's ``reliability``
gives, per fused class ``c``, the probability ``r_c`` that a prediction of ``c`` is right on
real data (measured as the class's precision, see ``scripts/measure_lidar_reliability.py``).
A prediction is then read as "right with probability ``r_c``, else uninformative":

    q = sum_c p_c (r_c e_c + (1 - r_c) u),   i.e.   q_k = r_k p_k + (1 - sum_c r_c p_c) / C,

with ``e_c`` the one-hot vector of ``c`` and ``u`` the uniform distribution over the ``C``
fused classes. ``q`` sums to one; with ``r = 1`` it is ``p``, with ``r = 0`` uniform. A point
the camera never sees keeps the entropy its class's reliability implies, and a class with
``r_c = 0`` is never asserted by the LiDAR alone: its mass is spread evenly over all
classes, so the point takes its best reliable class, with high entropy.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from semfuse_cli._arrays import F32
from semfuse_cli.taxonomy import Taxonomy


@dataclass(frozen=True, slots=True, eq=False)
class Reliability:
    """``(C,) float32`` reliability per fused class."""

    values: F32

    @classmethod
    def of(cls, spec: Mapping[str, float], taxonomy: Taxonomy) -> Reliability:
        """From a manifest's ``reliability`` mapping (``default``: unlisted classes, 1)."""
        values = np.full(taxonomy.num_classes, spec.get("default", 1.0), dtype=np.float32)
        for name, value in spec.items():
            if name != "default":
                values[taxonomy.id_of(name)] = value
        return cls(values)

    def planes(self, probabilities: F32) -> F32:
        """``(C, M)`` class planes -> calibrated ``(C, M)`` planes."""
        r = self.values[:, None]
        trusted = (r * probabilities).sum(axis=0, keepdims=True)
        out = r * probabilities
        out += (1.0 - trusted) / np.float32(self.values.shape[0])
        return np.asarray(out, dtype=np.float32)

    def pixels(self, probabilities: F32) -> F32:
        """``(..., C)`` probabilities -> calibrated ``(..., C)``."""
        trusted = probabilities @ self.values
        out = probabilities * self.values
        out += ((1.0 - trusted) / np.float32(self.values.shape[0]))[..., None]
        return np.asarray(out, dtype=np.float32)
