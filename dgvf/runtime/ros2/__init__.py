"""ROS 2 on the wire without ROS: CDR messages, the Zenoh keys of rmw_zenoh and
zenoh-bridge-ros2dds, and the attachment rmw_zenoh puts on every sample.

Pure Python on the standard library (struct, math, os, time), so a robot process can import it
without slowing its start. Nothing here talks to Zenoh: callers put and get the bytes.

    types.py       the message types, their names and hashes; decoded messages
    cdr.py         CDR encoding and decoding
    attachment.py  rmw_zenoh's attachment
    keys.py        ROS 2 names, the keys of rmw_zenoh and the bridge, rmw_zenoh's liveliness tokens
    topics.py      one robot's command and pose topics in one format (Ros2Topics)

Messages (docs/ros2.md has the same tables)
-------------------------------------------
Every payload is CDR (XCDR1 / "plain CDR", as rmw_zenoh's Fast-CDR and the bridge's CycloneDDS
write it): a 4-byte encapsulation header, then the message. The header is ``00 01 00 00``
(representation CDR_LE, options 0); encoders always write it, decoders also accept big-endian
``00 00 00 00`` and ignore the options. Every other representation (XCDR2, parameter lists) is
rejected. Alignment is relative to the first byte after the header: a value of n bytes starts
at a multiple of n (float64 at a multiple of 8). A string is a uint32 length that counts the
terminating NUL, the UTF-8 bytes, then the NUL. Offsets below are from the end of the header.

``geometry_msgs/msg/Twist`` (48 bytes, 52 with the header)::

    0   float64  linear.x      24  float64  angular.x
    8   float64  linear.y      32  float64  angular.y
    16  float64  linear.z      40  float64  angular.z

``std_msgs/msg/Header`` (starts every stamped message; frame_id of n UTF-8 bytes)::

    0   int32    stamp.sec
    4   uint32   stamp.nanosec         (< 10**9)
    8   uint32   L = n + 1             (length with the NUL)
    12  L bytes  frame_id, then NUL
        zero padding up to P = the next multiple of 8 after 12 + L

``geometry_msgs/msg/PoseStamped``: Header, then from P the Pose, 7 float64 (56 bytes)::

    P       position.x, P+8 position.y, P+16 position.z
    P+24    orientation.x, P+32 .y, P+40 .z, P+48 .w

``geometry_msgs/msg/TwistStamped``: Header, then from P the Twist above (48 bytes).

Decoders never raise: they return None for anything that is not such a message (wrong type,
truncated, unknown representation, a length past the end, a string of length 0 or not ending
in its NUL, with a NUL inside or not UTF-8, nanosec >= 10**9, more than 3 bytes after the
end). Up to 3 trailing bytes are allowed, because DDS pads serialized data to a multiple of 4.
Non-finite floats decode; the ``finite`` property of a decoded message says whether all of them
are finite, so a caller can reject it.
Encoders raise ValueError for values they cannot or must not send (NaN or infinite floats,
out-of-range integers, a NUL in a frame_id).

Keys
----
rmw_zenoh (rmw_zenoh's docs/design.md, "Topic and Service name mapping to Zenoh key
expressions"; liveliness_utils.cpp, ``TopicInfo``)::

    <domain_id>/<fully qualified topic name, no leading or trailing '/'>/<DDS type>/<type hash>
    0/robot3/cmd_vel/geometry_msgs::msg::dds_::Twist_/RIHS01_9c45bf16fe...

The slashes of the topic name stay (only the liveliness tokens replace them by '%'). The type
hash is REP-2016's RIHS01, the same for Humble's successors Iron, Jazzy, Kilted and Rolling;
Humble has none (``TYPE_HASH_NOT_SUPPORTED``, not verified here).

zenoh-bridge-ros2dds (``ros2_name_to_key_expr`` in zenoh-plugin-ros2dds)::

    <bridge namespace without leading '/'>/<topic name without leading '/'>
    robot3/cmd_vel

The bridge carries the CDR bytes with their encapsulation header unchanged, with no attachment;
the domain id is the bridge's own DDS setting and is not in the key.

Attachment (rmw_zenoh only)
---------------------------
rmw_zenoh's ``AttachmentData::serialize_to_zbytes`` (attachment_helpers.cpp) writes with the
zenoh-ext serializer: int64 sequence_number, int64 source_timestamp, std::array<uint8_t, 16>
source_gid. The array goes as a sequence, so its length comes first as LEB128. 33 bytes::

    0   int64 LE  sequence number (rmw_zenoh's publishers count from 1)
    8   int64 LE  source timestamp, ns since the UNIX epoch
    16  uint8     0x10, the GID's length (LEB128 of 16)
    17  16 bytes  publisher GID

An rmw_zenoh subscription drops every sample without an attachment (``SubscriptionData::init``,
"Unable to obtain attachment"). It needs no liveliness token from the publisher to deliver a
sample: tokens only feed the ROS graph (``ros2 topic info``, matched counts).
"""

from dgvf.runtime.ros2.attachment import (
    ATTACHMENT_BYTES,
    GID_BYTES,
    INT64_MAX,
    INT64_MIN,
    Attachment,
    AttachmentSequence,
    decode_attachment,
    encode_attachment,
)
from dgvf.runtime.ros2.cdr import (
    ENCAPSULATION_CDR_LE,
    decode_pose_stamped,
    decode_twist,
    decode_twist_stamped,
    encode_pose_stamped,
    encode_twist,
    encode_twist_stamped,
)
from dgvf.runtime.ros2.keys import (
    fully_qualified_name,
    qos_keyexpr,
    rmw_zenoh_endpoint_token,
    rmw_zenoh_key,
    rmw_zenoh_node_token,
    ros2dds_key,
)
from dgvf.runtime.ros2.topics import (
    FORMATS,
    Ros2Topics,
)
from dgvf.runtime.ros2.types import (
    INT32_MAX,
    INT32_MIN,
    NANOSECONDS_PER_SECOND,
    POSE_STAMPED,
    TWIST,
    TWIST_STAMPED,
    TYPE_HASH_NOT_SUPPORTED,
    MessageType,
    PoseStamped,
    Quaternion,
    Time,
    Twist,
    TwistStamped,
    Vector3,
    dds_type_name,
    quaternion_from_yaw,
    yaw_from_quaternion,
)

__all__ = [
    "ATTACHMENT_BYTES",
    "ENCAPSULATION_CDR_LE",
    "FORMATS",
    "GID_BYTES",
    "INT32_MAX",
    "INT32_MIN",
    "INT64_MAX",
    "INT64_MIN",
    "NANOSECONDS_PER_SECOND",
    "POSE_STAMPED",
    "TWIST",
    "TWIST_STAMPED",
    "TYPE_HASH_NOT_SUPPORTED",
    "Attachment",
    "AttachmentSequence",
    "MessageType",
    "PoseStamped",
    "Quaternion",
    "Ros2Topics",
    "Time",
    "Twist",
    "TwistStamped",
    "Vector3",
    "dds_type_name",
    "decode_attachment",
    "decode_pose_stamped",
    "decode_twist",
    "decode_twist_stamped",
    "encode_attachment",
    "encode_pose_stamped",
    "encode_twist",
    "encode_twist_stamped",
    "fully_qualified_name",
    "qos_keyexpr",
    "quaternion_from_yaw",
    "rmw_zenoh_endpoint_token",
    "rmw_zenoh_key",
    "rmw_zenoh_node_token",
    "ros2dds_key",
    "yaw_from_quaternion",
]
