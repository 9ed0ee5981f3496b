"""The fused class set, its colours and the label maps into it, as data.

``taxonomy.yaml`` (beside this file) defines the C = 15 scored classes (id, name, colour,
dynamic flag, temporal smoothing weight of Eq. 4) and the ignored ``unlabeled`` id 255; one
``map_*.yaml`` file per source label set (SemanticKITTI raw and training ids, Mapillary
Vistas, COCO, FLIR ADAS, HIT-UAV, the bundled 3-class detectors) maps source ids to fused
classes by name, in the style of semantic-kitti.yaml's ``learning_map``.

Example::

    tax = load_taxonomy()
    kitti = tax.label_map("semantickitti")
    fused = kitti(raw_labels & 0xFFFF)      # (N,) uint8 fused ids, 255 = unlabeled
    rgb = tax.colorize(fused)               # (N, 3) uint8
"""

from semfuse_cli.taxonomy._loader import BUNDLED_TAXONOMY, load_taxonomy
from semfuse_cli.taxonomy._taxonomy import ClassInfo, LabelMap, Taxonomy
from semfuse_cli.taxonomy.errors import TaxonomyError

__all__ = [
    "BUNDLED_TAXONOMY",
    "ClassInfo",
    "LabelMap",
    "Taxonomy",
    "TaxonomyError",
    "load_taxonomy",
]
