"""The fused-taxonomy ids of the classes the simulator paints its surfaces with.

Ids are looked up by name in the bundled taxonomy (taxonomy is data), once per process.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, fields

from semfuse_cli.taxonomy import load_taxonomy


@dataclass(frozen=True, slots=True)
class ClassIds:
    """Fused class id of every class the scene uses (``uint8`` labels), and ``unlabeled``."""

    road: int
    sidewalk: int
    building: int
    barrier: int
    pole: int
    traffic_sign: int
    vegetation: int
    terrain: int
    sky: int
    person: int
    bicycle: int
    car: int
    truck: int
    water: int
    other_object: int
    unlabeled: int
    num_classes: int

    @property
    def boxed(self) -> tuple[int, ...]:
        """Classes that get 2-D ground-truth boxes: person, bicycle, car, truck."""
        return (self.person, self.bicycle, self.car, self.truck)


@functools.cache
def class_ids() -> ClassIds:
    """The ids of the bundled fused taxonomy (raises ``TaxonomyError`` if a name is missing)."""
    tax = load_taxonomy()
    names = [f.name for f in fields(ClassIds) if f.name not in ("unlabeled", "num_classes")]
    ids = {name: tax.id_of(name) for name in names}
    return ClassIds(**ids, unlabeled=tax.unlabeled_id, num_classes=tax.num_classes)


@functools.cache
def class_names() -> tuple[str, ...]:
    """Fused class names by id (index = id)."""
    return tuple(c.name for c in load_taxonomy().classes)
