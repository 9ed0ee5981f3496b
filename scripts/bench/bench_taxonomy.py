"""Benchmark the taxonomy package: loading and the vectorized label-map lookups.

Prints one line per figure (``name: value unit``) and exits 0. Inputs are synthetic, sized
like the paper's data: a 64-beam scan (123,389 points, SemanticKITTI ids with instance bits)
and an 849 x 481 Mapillary Vistas segmentation (the paper's input resolution).
"""

from __future__ import annotations

import numpy as np
from timing import best_ms

from semfuse_cli.taxonomy import BUNDLED_TAXONOMY, load_taxonomy


def main() -> None:
    rng = np.random.default_rng(0)
    print(f"load_taxonomy_uncached: {best_ms(lambda: load_taxonomy(BUNDLED_TAXONOMY), 5):.2f} ms")
    tax = load_taxonomy()
    kitti = tax.label_map("semantickitti")
    raw_ids = np.array(sorted(kitti.names), dtype=np.uint32)
    labels = rng.choice(raw_ids, size=123_389) | (
        rng.integers(0, 50, 123_389, dtype=np.uint32) << 16
    )
    ms = best_ms(lambda: kitti(labels & 0xFFFF), 20)
    print(f"semantickitti_map_123k_points: {ms:.3f} ms")
    print(f"semantickitti_map_throughput: {123_389 / ms / 1e3:.1f} Mpoints/s")
    vistas = tax.label_map("mapillary_vistas")
    seg = rng.integers(0, 66, size=(481, 849), dtype=np.uint8)
    print(f"vistas_map_849x481_image: {best_ms(lambda: vistas(seg), 20):.3f} ms")
    fused = vistas(seg)
    print(f"colorize_849x481_image: {best_ms(lambda: tax.colorize(fused), 20):.3f} ms")


if __name__ == "__main__":
    main()
