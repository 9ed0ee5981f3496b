"""``Surfaces``: what the camera images are shaded from (:mod:`.rgb`, :mod:`.thermal`)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from semfuse_cli._arrays import F32, F64, Bool, Floats
from semfuse_cli.sim._linalg import dot3
from semfuse_cli.sim.materials import MaterialTable
from semfuse_cli.sim.raycast import SceneCaster


@dataclass(frozen=True, slots=True, eq=False)
class Surfaces:
    """The scene's surfaces as a camera shades them: ``caster`` gives every hit triangle
    its row in ``materials``; ``sun`` is the unit vector towards the sun (map frame)."""

    caster: SceneCaster
    materials: MaterialTable
    sun: F64

    def direct_sun(self, normal: F32, lit: Bool | None) -> Floats:
        """``max(0, n . s)`` of each hit, 0 where ``lit`` puts it in a cast shadow (None:
        no shadows)."""
        direct = np.clip(dot3(normal, self.sun), 0.0, 1.0)
        return np.asarray(direct if lit is None else direct * lit)
