"""Reading and writing flight logs (MCAP, ROS 1 bags, ROS 2 bag folders).

``open_log`` streams time-ordered :class:`LogMessage` records from any supported log;
``decode_message`` turns one into a typed frame; ``open_writer`` and :mod:`encode` make logs.
"""

from semfuse_cli.logs import encode
from semfuse_cli.logs._log import Log
from semfuse_cli.logs.decode import DECODERS, Frame, ImageBounds, decode_message, depth_from_image
from semfuse_cli.logs.errors import (
    CorruptLogError,
    DecodeError,
    LogError,
    LogNotFoundError,
    LogWriteError,
    UnknownMessageTypeError,
    UnsupportedLogError,
)
from semfuse_cli.logs.provenance import check_replaceable, written_by_semfuse
from semfuse_cli.logs.reader import BACKENDS, open_log
from semfuse_cli.logs.records import LogMessage, TopicSummary
from semfuse_cli.logs.write import FORMATS, LogFormat, LogWriter, open_writer

__all__ = [
    "BACKENDS",
    "DECODERS",
    "FORMATS",
    "CorruptLogError",
    "DecodeError",
    "Frame",
    "ImageBounds",
    "Log",
    "LogError",
    "LogFormat",
    "LogMessage",
    "LogNotFoundError",
    "LogWriteError",
    "LogWriter",
    "TopicSummary",
    "UnknownMessageTypeError",
    "UnsupportedLogError",
    "check_replaceable",
    "decode_message",
    "depth_from_image",
    "encode",
    "open_log",
    "open_writer",
    "written_by_semfuse",
]
