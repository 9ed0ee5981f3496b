"""The array type aliases the packages share (shapes are noted where the arrays are used)."""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

F16 = NDArray[np.float16]
F32 = NDArray[np.float32]
F64 = NDArray[np.float64]
I64 = NDArray[np.int64]
U64 = NDArray[np.uint64]
#: Named columns of equal length (a map's voxels, a tile's rows).
Columns = dict[str, NDArray[Any]]
