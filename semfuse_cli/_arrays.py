"""The array type aliases the packages share (shapes are noted where the arrays are used)."""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

F16 = NDArray[np.float16]
F32 = NDArray[np.float32]
F64 = NDArray[np.float64]
I32 = NDArray[np.int32]
I64 = NDArray[np.int64]
#: Any dtype, for functions that take several.
Array = NDArray[Any]
U8 = NDArray[np.uint8]
U16 = NDArray[np.uint16]
U32 = NDArray[np.uint32]
U64 = NDArray[np.uint64]
Bool = NDArray[np.bool_]
#: Named columns of equal length (a map's voxels, a tile's rows).
Columns = dict[str, NDArray[Any]]
#: Indices into another array (numpy's own index type).
Index = NDArray[np.intp]
#: Any float, any integer.
Floats = NDArray[np.floating]
Ints = NDArray[np.integer]
