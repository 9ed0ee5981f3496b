"""The ``foxglove_msgs`` ROS 2 messages the semantic MCAP uses, in a type store of their own.

ROS has no message for 2-D image annotations; Foxglove's Image panel reads
``foxglove_msgs/msg/ImageAnnotations`` from a ROS 2 MCAP (``ros2msg`` schema, CDR). The
definitions below are the field lists of Foxglove's published ROS 2 package (names, types and
order are what the viewer matches); the store is ROS 2 Humble plus these, so one writer
serializes every message of the file.
"""

from __future__ import annotations

from functools import cache

from rosbags.typesys import Stores, get_types_from_msg, get_typestore
from rosbags.typesys.store import Typestore

IMAGE_ANNOTATIONS = "foxglove_msgs/msg/ImageAnnotations"
POINTS_ANNOTATION = "foxglove_msgs/msg/PointsAnnotation"
TEXT_ANNOTATION = "foxglove_msgs/msg/TextAnnotation"
CIRCLE_ANNOTATION = "foxglove_msgs/msg/CircleAnnotation"
COLOR = "foxglove_msgs/msg/Color"
POINT2 = "foxglove_msgs/msg/Point2"

#: PointsAnnotation.type: a closed polygon through the points.
LINE_LOOP = 2

_DEFINITIONS = {
    COLOR: "float64 r\nfloat64 g\nfloat64 b\nfloat64 a\n",
    POINT2: "float64 x\nfloat64 y\n",
    CIRCLE_ANNOTATION: (
        "builtin_interfaces/Time timestamp\n"
        "foxglove_msgs/Point2 position\n"
        "float64 diameter\n"
        "float64 thickness\n"
        "foxglove_msgs/Color fill_color\n"
        "foxglove_msgs/Color outline_color\n"
    ),
    POINTS_ANNOTATION: (
        "uint8 UNKNOWN=0\nuint8 POINTS=1\nuint8 LINE_LOOP=2\nuint8 LINE_STRIP=3\n"
        "uint8 LINE_LIST=4\n"
        "builtin_interfaces/Time timestamp\n"
        "uint8 type\n"
        "foxglove_msgs/Point2[] points\n"
        "foxglove_msgs/Color outline_color\n"
        "foxglove_msgs/Color[] outline_colors\n"
        "foxglove_msgs/Color fill_color\n"
        "float64 thickness\n"
    ),
    TEXT_ANNOTATION: (
        "builtin_interfaces/Time timestamp\n"
        "foxglove_msgs/Point2 position\n"
        "string text\n"
        "float64 font_size\n"
        "foxglove_msgs/Color text_color\n"
        "foxglove_msgs/Color background_color\n"
    ),
    IMAGE_ANNOTATIONS: (
        "foxglove_msgs/CircleAnnotation[] circles\n"
        "foxglove_msgs/PointsAnnotation[] points\n"
        "foxglove_msgs/TextAnnotation[] labels\n"
    ),
}


@cache
def semantic_store() -> Typestore:
    """ROS 2 Humble with the ``foxglove_msgs`` annotations registered (a store of its
    own: the logs package's Humble store stays as it is)."""
    store = get_typestore(Stores.ROS2_HUMBLE)
    types = {}
    for name, text in _DEFINITIONS.items():
        types.update(get_types_from_msg(text, name))
    store.register(types)
    return store
