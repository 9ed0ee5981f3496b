"""File formats and file writing shared by the stage packages.

* :mod:`~semfuse_cli.io.atomic` — every file semfuse writes goes through a
  ``.<name>.partial`` file that is renamed when complete, so an interrupted run leaves only
  whole files (JSON, YAML, text and bytes helpers included).
* :mod:`~semfuse_cli.io.page_cache` — written files released from the page cache behind
  the writer (the per-scan clouds of a run).
* :mod:`~semfuse_cli.io.ply` — the PLY reader (ascii, binary little- and big-endian) and the
  writing core (header + packed structured records).

The stage packages that use them (export, evaluation, mapping) re-raise this package's
errors as their own at their boundary.
"""

from semfuse_cli.io.atomic import (
    PARTIAL_SUFFIX,
    Partial,
    atomic_write,
    copy_file_atomic,
    partial_path,
    to_plain,
    write_bytes_atomic,
    write_json_atomic,
    write_text_atomic,
    write_yaml_atomic,
)
from semfuse_cli.io.errors import FileError, FileInputError, FileWriteError, PlyFormatError
from semfuse_cli.io.page_cache import ReleaseBehind
from semfuse_cli.io.ply import (
    WRITE_TYPES,
    PlyElement,
    PlyFormat,
    PlyHeader,
    PlyProperty,
    is_property_name,
    ply_header,
    ply_properties,
    read_ply,
    read_ply_header,
    write_ply,
)

__all__ = [
    "PARTIAL_SUFFIX",
    "WRITE_TYPES",
    "FileError",
    "FileInputError",
    "FileWriteError",
    "Partial",
    "PlyElement",
    "PlyFormat",
    "PlyFormatError",
    "PlyHeader",
    "PlyProperty",
    "ReleaseBehind",
    "atomic_write",
    "copy_file_atomic",
    "is_property_name",
    "partial_path",
    "ply_header",
    "ply_properties",
    "read_ply",
    "read_ply_header",
    "to_plain",
    "write_bytes_atomic",
    "write_json_atomic",
    "write_ply",
    "write_text_atomic",
    "write_yaml_atomic",
]
