"""ROS 2 on the wire: our CDR bytes against rosbags' codec (written by others, from the ROS 2
message definitions), the rmw_zenoh attachment against Zenoh's own serializer, and the keys and
tokens against the examples in rmw_zenoh's docs/design.md."""

import math
import struct

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from rosbags.typesys import Stores, get_typestore

from dgvf.runtime import ros2

STORES = {"humble": Stores.ROS2_HUMBLE, "jazzy": Stores.ROS2_JAZZY}
JAZZY = get_typestore(Stores.ROS2_JAZZY)


@pytest.fixture(params=sorted(STORES), scope="module")
def store(request):
    return get_typestore(STORES[request.param])


# rosbags messages --------------------------------------------------------------------------

def rb_header(ts, stamp, frame_id):
    Header, Time = ts.types["std_msgs/msg/Header"], ts.types["builtin_interfaces/msg/Time"]
    return Header(stamp=Time(sec=stamp[0], nanosec=stamp[1]), frame_id=frame_id)


def rb_twist(ts, linear, angular):
    Twist, Vector3 = ts.types["geometry_msgs/msg/Twist"], ts.types["geometry_msgs/msg/Vector3"]
    return Twist(linear=Vector3(*linear), angular=Vector3(*angular))


def rb_twist_stamped(ts, stamp, frame_id, linear, angular):
    return ts.types["geometry_msgs/msg/TwistStamped"](
        header=rb_header(ts, stamp, frame_id), twist=rb_twist(ts, linear, angular))


def rb_pose_stamped(ts, stamp, frame_id, position, orientation):
    Pose, Point = ts.types["geometry_msgs/msg/Pose"], ts.types["geometry_msgs/msg/Point"]
    Quaternion = ts.types["geometry_msgs/msg/Quaternion"]
    return ts.types["geometry_msgs/msg/PoseStamped"](
        header=rb_header(ts, stamp, frame_id),
        pose=Pose(position=Point(*position), orientation=Quaternion(*orientation)))


def rb_vector(v):
    return (v.x, v.y, v.z)


def rb_stamp(header):
    return (header.stamp.sec, header.stamp.nanosec)


def same_floats(a, b):
    """Equal bit for bit (so NaN equals NaN and -0.0 differs from 0.0)."""
    return struct.pack(f"<{len(a)}d", *a) == struct.pack(f"<{len(b)}d", *b)


# Frame ids whose string ends at each offset modulo 8, so every amount of padding before the
# float64s (0 to 7 bytes) is exercised: a NUL-terminated string of n bytes ends at 12 + n + 1.
# UTF-8 beyond ASCII counts in bytes ("wörld" is 6, "機器人" 9).
FRAME_IDS = ["", "a", "ab", "map", "odom", "robot", "robot3", "laser_0", "base_link",
             "robot3/base_link", "wörld", "機器人"]


# CDR: our encoders, rosbags' decoder, and the bytes themselves -----------------------------

def test_a_twist_is_the_header_and_six_little_endian_doubles():
    raw = ros2.encode_twist((1.0, 2.0, 3.0), (4.0, 5.0, 6.0))
    assert raw == bytes.fromhex("00010000") + struct.pack("<6d", 1, 2, 3, 4, 5, 6)
    assert len(raw) == 52


def test_twist_bytes_equal_rosbags_and_decode_there(store):
    linear, angular = (0.5, -0.0, 1e-300), (-2.25, 3.0, 1e300)
    raw = ros2.encode_twist(linear, angular)
    assert raw == bytes(store.serialize_cdr(rb_twist(store, linear, angular),
                                            "geometry_msgs/msg/Twist"))
    msg = store.deserialize_cdr(raw, "geometry_msgs/msg/Twist")
    assert same_floats(rb_vector(msg.linear) + rb_vector(msg.angular), linear + angular)


@pytest.mark.parametrize("frame_id", FRAME_IDS)
def test_pose_stamped_bytes_equal_rosbags_and_decode_there(store, frame_id):
    stamp, position, orientation = (1_700_000_123, 999_999_999), (1.5, -2.0, 0.25), \
        (0.1, -0.2, 0.3, 0.9273618495495703)
    raw = ros2.encode_pose_stamped(ros2.Time(*stamp), frame_id, position, orientation)
    assert raw == bytes(store.serialize_cdr(
        rb_pose_stamped(store, stamp, frame_id, position, orientation),
        "geometry_msgs/msg/PoseStamped"))
    msg = store.deserialize_cdr(raw, "geometry_msgs/msg/PoseStamped")
    assert rb_stamp(msg.header) == stamp and msg.header.frame_id == frame_id
    p, q = msg.pose.position, msg.pose.orientation
    assert (p.x, p.y, p.z) == position and (q.x, q.y, q.z, q.w) == orientation


@pytest.mark.parametrize("frame_id", FRAME_IDS)
def test_twist_stamped_bytes_equal_rosbags_and_decode_there(store, frame_id):
    stamp, linear, angular = (-5, 1), (0.3, 0.0, -0.1), (0.0, 0.0, 0.7)
    raw = ros2.encode_twist_stamped(ros2.Time(*stamp), frame_id, linear, angular)
    assert raw == bytes(store.serialize_cdr(
        rb_twist_stamped(store, stamp, frame_id, linear, angular),
        "geometry_msgs/msg/TwistStamped"))
    msg = store.deserialize_cdr(raw, "geometry_msgs/msg/TwistStamped")
    assert rb_stamp(msg.header) == stamp and msg.header.frame_id == frame_id
    assert rb_vector(msg.twist.linear) == linear and rb_vector(msg.twist.angular) == angular


def test_the_frame_ids_exercise_every_amount_of_padding():
    assert {-(12 + len(f.encode()) + 1) % 8 for f in FRAME_IDS} == set(range(8))


def test_the_pose_starts_at_the_next_multiple_of_eight_after_the_frame_id():
    # "ab": length 3 at body offset 8, bytes 12..14, the NUL at 14, one zero, the pose at 16.
    raw = ros2.encode_pose_stamped(ros2.Time(7, 8), "ab", (1.0, 2.0, 3.0), (0.0, 0.0, 0.0, 1.0))
    body = raw[4:]
    assert struct.unpack_from("<iII", body) == (7, 8, 3)
    assert body[12:16] == b"ab\x00\x00"
    assert struct.unpack_from("<7d", body, 16) == (1.0, 2.0, 3.0, 0.0, 0.0, 0.0, 1.0)
    assert len(body) == 16 + 56


# CDR: rosbags' encoder, our decoders -------------------------------------------------------

@pytest.mark.parametrize("little_endian", [True, False])
def test_our_decoders_read_rosbags_bytes_of_either_byte_order(store, little_endian):
    def cdr(msg, typename):
        return bytes(store.serialize_cdr(msg, typename, little_endian=little_endian))

    twist = ros2.decode_twist(cdr(rb_twist(store, (1, 2, 3), (4, 5, 6)), "geometry_msgs/msg/Twist"))
    assert twist == ros2.Twist((1.0, 2.0, 3.0), (4.0, 5.0, 6.0)) and twist.finite
    for frame_id in FRAME_IDS:
        pose = ros2.decode_pose_stamped(cdr(
            rb_pose_stamped(store, (3, 4), frame_id, (1, 2, 3), (0, 0, 0.6, 0.8)),
            "geometry_msgs/msg/PoseStamped"))
        assert pose == ros2.PoseStamped(ros2.Time(3, 4), frame_id, (1.0, 2.0, 3.0),
                                        (0.0, 0.0, 0.6, 0.8))
        stamped = ros2.decode_twist_stamped(cdr(
            rb_twist_stamped(store, (5, 6), frame_id, (1, 0, 0), (0, 0, -1)),
            "geometry_msgs/msg/TwistStamped"))
        assert stamped == ros2.TwistStamped(ros2.Time(5, 6), frame_id,
                                            ros2.Twist((1.0, 0.0, 0.0), (0.0, 0.0, -1.0)))


# Property tests ----------------------------------------------------------------------------

finite = st.floats(allow_nan=False, allow_infinity=False)
any_float = st.floats(allow_nan=True, allow_infinity=True)
vector3 = st.tuples(finite, finite, finite)
quaternion = st.tuples(finite, finite, finite, finite)
stamps = st.tuples(st.integers(ros2.INT32_MIN, ros2.INT32_MAX), st.integers(0, 10**9 - 1))
# Any text a frame_id can hold: no NUL (it would end the string), no lone surrogates (not UTF-8).
frame_ids = st.text(st.characters(blacklist_categories=("Cs",), blacklist_characters="\x00"),
                    max_size=40)


@settings(max_examples=300, deadline=None)
@given(stamp=stamps, frame_id=frame_ids, position=vector3, orientation=quaternion)
def test_any_pose_stamped_round_trips_through_rosbags_both_ways(stamp, frame_id, position,
                                                               orientation):
    raw = ros2.encode_pose_stamped(ros2.Time(*stamp), frame_id, position, orientation)
    rb = rb_pose_stamped(JAZZY, stamp, frame_id, position, orientation)
    assert raw == bytes(JAZZY.serialize_cdr(rb, "geometry_msgs/msg/PoseStamped"))
    msg = JAZZY.deserialize_cdr(raw, "geometry_msgs/msg/PoseStamped")
    p, q = msg.pose.position, msg.pose.orientation
    assert rb_stamp(msg.header) == stamp and msg.header.frame_id == frame_id
    assert same_floats((p.x, p.y, p.z, q.x, q.y, q.z, q.w), position + orientation)
    big_endian = bytes(JAZZY.serialize_cdr(rb, "geometry_msgs/msg/PoseStamped",
                                           little_endian=False))
    decoded = ros2.decode_pose_stamped(big_endian)
    assert decoded.stamp == stamp and decoded.frame_id == frame_id and decoded.finite
    assert same_floats(decoded.position + decoded.orientation, position + orientation)


@settings(max_examples=300, deadline=None)
@given(stamp=stamps, frame_id=frame_ids, linear=vector3, angular=vector3)
def test_any_twist_and_twist_stamped_round_trip_through_rosbags(stamp, frame_id, linear, angular):
    raw = ros2.encode_twist(linear, angular)
    msg = JAZZY.deserialize_cdr(raw, "geometry_msgs/msg/Twist")
    assert same_floats(rb_vector(msg.linear) + rb_vector(msg.angular), linear + angular)
    decoded = ros2.decode_twist(bytes(JAZZY.serialize_cdr(
        rb_twist(JAZZY, linear, angular), "geometry_msgs/msg/Twist")))
    assert same_floats(decoded.linear + decoded.angular, linear + angular)

    raw = ros2.encode_twist_stamped(ros2.Time(*stamp), frame_id, linear, angular)
    msg = JAZZY.deserialize_cdr(raw, "geometry_msgs/msg/TwistStamped")
    assert rb_stamp(msg.header) == stamp and msg.header.frame_id == frame_id
    assert same_floats(rb_vector(msg.twist.linear) + rb_vector(msg.twist.angular),
                       linear + angular)
    decoded = ros2.decode_twist_stamped(bytes(JAZZY.serialize_cdr(
        rb_twist_stamped(JAZZY, stamp, frame_id, linear, angular),
        "geometry_msgs/msg/TwistStamped")))
    assert decoded.stamp == stamp and decoded.frame_id == frame_id
    assert same_floats(decoded.twist.linear + decoded.twist.angular, linear + angular)


@given(values=st.tuples(*[any_float] * 7), frame_id=frame_ids)
def test_non_finite_values_decode_and_are_reported_not_finite(values, frame_id):
    pose = ros2.decode_pose_stamped(bytes(JAZZY.serialize_cdr(
        rb_pose_stamped(JAZZY, (0, 0), frame_id, values[:3], values[3:]),
        "geometry_msgs/msg/PoseStamped")))
    assert pose.finite == all(map(math.isfinite, values))
    twist = ros2.decode_twist(bytes(JAZZY.serialize_cdr(
        rb_twist(JAZZY, values[:3], values[3:6]), "geometry_msgs/msg/Twist")))
    assert twist.finite == all(map(math.isfinite, values[:6]))


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_encoders_refuse_non_finite_values(bad):
    with pytest.raises(ValueError, match="not finite"):
        ros2.encode_twist((bad, 0, 0), (0, 0, 0))
    with pytest.raises(ValueError, match="not finite"):
        ros2.encode_pose_stamped(ros2.Time(0, 0), "map", (0, 0, 0), (0, 0, 0, bad))
    with pytest.raises(ValueError, match="not finite"):
        ros2.Ros2Topics().encode_twist(0.1, bad)
    with pytest.raises(ValueError, match="not finite"):
        ros2.Time.from_seconds(bad)


def test_encoders_refuse_what_the_message_cannot_hold():
    with pytest.raises(ValueError, match="NUL"):
        ros2.encode_pose_stamped(ros2.Time(0, 0), "a\x00b", (0, 0, 0), (0, 0, 0, 1))
    with pytest.raises(ValueError, match="builtin_interfaces/Time"):
        ros2.encode_twist_stamped(ros2.Time(0, 10**9), "", (0, 0, 0), (0, 0, 0))
    with pytest.raises(ValueError, match="builtin_interfaces/Time"):
        ros2.encode_twist_stamped(ros2.Time(2**31, 0), "", (0, 0, 0), (0, 0, 0))
    with pytest.raises(ValueError, match="needs 3 values"):
        ros2.encode_twist((0, 0), (0, 0, 0))


# Fuzz: decoders never raise ----------------------------------------------------------------

DECODERS = (ros2.decode_twist, ros2.decode_twist_stamped, ros2.decode_pose_stamped,
            ros2.decode_attachment)
VALID = [
    ros2.encode_twist((1, 2, 3), (4, 5, 6)),
    ros2.encode_twist_stamped(ros2.Time(1, 2), "robot3/base_link", (1, 2, 3), (4, 5, 6)),
    ros2.encode_pose_stamped(ros2.Time(1, 2), "ab", (1, 2, 3), (0, 0, 0, 1)),
]


def test_every_truncation_of_a_message_is_rejected():
    for raw, decode in zip(VALID, DECODERS[:3], strict=True):
        assert decode(raw) is not None
        for n in range(len(raw)):
            assert decode(raw[:n]) is None, (decode.__name__, n)


@settings(max_examples=500, deadline=None)
@given(data=st.binary(max_size=120))
def test_random_bytes_never_raise_and_what_we_accept_rosbags_reads_alike(data):
    for head in (b"", b"\x00\x01\x00\x00", b"\x00\x00\x00\x00"):
        raw = head + data
        for decode in DECODERS:
            decode(raw)
        pose = ros2.decode_pose_stamped(raw)
        if pose is not None:
            msg = JAZZY.deserialize_cdr(raw, "geometry_msgs/msg/PoseStamped")
            assert rb_stamp(msg.header) == pose.stamp and msg.header.frame_id == pose.frame_id
        twist = ros2.decode_twist(raw)
        if twist is not None:
            msg = JAZZY.deserialize_cdr(raw, "geometry_msgs/msg/Twist")
            assert same_floats(rb_vector(msg.linear) + rb_vector(msg.angular),
                               twist.linear + twist.angular)


@settings(max_examples=300, deadline=None)
@given(index=st.integers(0, 10**6), byte=st.integers(0, 255), which=st.integers(0, 2))
def test_a_corrupted_byte_never_raises(index, byte, which):
    raw = bytearray(VALID[which])
    raw[index % len(raw)] = byte
    for decode in DECODERS:
        decode(bytes(raw))
        decode(memoryview(raw))


@pytest.mark.parametrize("payload", [None, "text", 42, [0, 1, 0, 0], b"", b"\x00\x01"])
def test_what_is_not_bytes_or_too_short_decodes_to_none(payload):
    for decode in DECODERS:
        assert decode(payload) is None


@pytest.mark.parametrize("mutate, why", [
    (lambda b: b[:1] + b"\x07" + b[2:], "XCDR2 representation"),
    (lambda b: b[:1] + b"\x03" + b[2:], "parameter-list representation"),
    (lambda b: b + b"\x00" * 4, "4 trailing bytes"),
    (lambda b: b[:8] + struct.pack("<I", 10**9) + b[12:], "nanosec >= 10**9"),
    (lambda b: b[:12] + struct.pack("<I", 1000) + b[16:], "string past the end"),
    (lambda b: b[:12] + struct.pack("<I", 4) + b[16:], "a NUL inside the frame_id"),
    (lambda b: b[:12] + struct.pack("<I", 0) + b[16:], "a string of length 0 (no NUL)"),
    (lambda b: b[:12] + struct.pack("<I", 5) + b[16:], "a longer string leaves no room"),
    (lambda b: b[:16] + b"\xff" + b[17:], "frame_id not UTF-8"),
    (lambda b: b[:18] + b"x" + b[19:], "frame_id without its NUL"),
])
def test_malformed_pose_stamped_is_rejected(mutate, why):
    # Payload bytes: 0-3 encapsulation, 4-7 sec, 8-11 nanosec, 12-15 the length 3,
    # 16-18 "ab" and its NUL, 19 padding, 20-75 the pose.
    raw = ros2.encode_pose_stamped(ros2.Time(1, 2), "ab", (1, 2, 3), (0, 0, 0, 1))
    assert raw[12:20] == b"\x03\x00\x00\x00ab\x00\x00"
    assert ros2.decode_pose_stamped(raw) is not None
    assert ros2.decode_pose_stamped(mutate(raw)) is None, why


def test_up_to_three_bytes_of_padding_are_accepted_as_dds_writes_them():
    raw = VALID[0]
    for pad in range(4):
        assert ros2.decode_twist(raw + b"\x00" * pad) == ros2.decode_twist(raw)
        JAZZY.deserialize_cdr(raw + b"\x00" * pad, "geometry_msgs/msg/Twist")   # rosbags too


# Angles and times --------------------------------------------------------------------------

@given(yaw=st.floats(-math.pi, math.pi), scale=st.floats(1e-3, 1e3))
def test_yaw_survives_the_quaternion_and_its_scale(yaw, scale):
    q = ros2.quaternion_from_yaw(yaw)
    assert math.isclose(math.fsum(c * c for c in q), 1.0)
    back = ros2.yaw_from_quaternion(*(scale * c for c in q))
    assert math.isclose(math.remainder(back - yaw, math.tau), 0.0, abs_tol=1e-9)


@given(q=st.tuples(*[st.floats(-1, 1)] * 4).filter(lambda q: math.fsum(c * c for c in q) > 1e-3))
def test_yaw_is_the_heading_of_the_rotated_x_axis(q):
    # The x axis rotated by q is the first column of q's rotation matrix; its heading in the
    # plane is the z-y-x Euler yaw, computed here from the matrix, not from the quaternion.
    x, y, z, w = q
    n = x * x + y * y + z * z + w * w
    r00 = 1 - 2 * (y * y + z * z) / n
    r10 = 2 * (x * y + w * z) / n
    if math.hypot(r00, r10) < 1e-6:
        return  # the x axis points straight up or down: no heading
    expected = math.atan2(r10, r00)
    got = ros2.yaw_from_quaternion(x, y, z, w)
    assert math.isclose(math.remainder(got - expected, math.tau), 0.0, abs_tol=1e-6)


@pytest.mark.parametrize("t, stamp", [
    (0.0, (0, 0)), (1.5, (1, 500_000_000)), (-0.25, (-1, 750_000_000)),
    (0.9999999999, (1, 0)),
    (1_700_000_000.123456789, (1_700_000_000, 123_456_717)),   # the float is ...0.12345671654
])
def test_time_stamps_from_seconds(t, stamp):
    assert ros2.Time.from_seconds(t) == stamp


def test_time_stamps_outside_int32_seconds_are_refused():
    with pytest.raises(ValueError, match="int32"):
        ros2.Time.from_seconds(2.0**31)
    assert ros2.Time.from_seconds(2.0**31 - 1) == (2**31 - 1, 0)


@given(t=st.floats(-2.0**31, 2.0**31 - 1))
def test_seconds_to_stamp_and_back_lose_at_most_the_float_precision(t):
    stamp = ros2.Time.from_seconds(t)
    assert 0 <= stamp.nanosec < 10**9
    assert math.isclose(stamp.to_seconds(), t, rel_tol=1e-15, abs_tol=1e-9)


# The rmw_zenoh attachment, against Zenoh's own serializer ----------------------------------

GID = bytes(range(0xA0, 0xB0))


def test_the_attachment_layout_of_rmw_zenoh_design_md():
    # design.md, "Publishers": 8 bytes sequence number (int64 LE), 8 bytes timestamp (int64 LE,
    # ns since the UNIX epoch), 1 byte the GID's length (16), 16 bytes the GID.
    raw = ros2.encode_attachment(7, 1_700_000_000_123_456_789, GID)
    assert raw == (struct.pack("<q", 7) + struct.pack("<q", 1_700_000_000_123_456_789)
                   + b"\x10" + GID)
    assert len(raw) == ros2.ATTACHMENT_BYTES == 33
    assert ros2.decode_attachment(raw) == (7, 1_700_000_000_123_456_789, GID)


@given(seq=st.integers(ros2.INT64_MIN, ros2.INT64_MAX),
       stamp=st.integers(ros2.INT64_MIN, ros2.INT64_MAX), gid=st.binary(min_size=16, max_size=16))
def test_the_attachment_is_what_zenoh_ext_serializes_for_rmw_zenoh(seq, stamp, gid):
    # rmw_zenoh serializes int64, int64, std::array<uint8_t, 16> with zenoh-ext's serializer;
    # zenoh-python's z_serialize is the same serializer (bytes and a uint8 list: a sequence).
    from zenoh import ZBytes
    from zenoh.ext import Int64, UInt8, z_deserialize, z_serialize

    ours = ros2.encode_attachment(seq, stamp, gid)
    assert ours == z_serialize((Int64(seq), Int64(stamp), gid)).to_bytes()
    assert ours == z_serialize((Int64(seq), Int64(stamp), [UInt8(b) for b in gid])).to_bytes()
    assert z_deserialize(tuple[Int64, Int64, bytes], ZBytes(ours)) == (seq, stamp, gid)
    assert ros2.decode_attachment(ours) == (seq, stamp, gid)


@settings(max_examples=300, deadline=None)
@given(data=st.binary(max_size=64))
def test_attachment_decoding_never_raises(data):
    decoded = ros2.decode_attachment(data)
    assert decoded is None or (len(data) >= 33 and data[16] == 16)


def test_attachments_with_a_wrong_gid_length_are_rejected():
    raw = ros2.encode_attachment(1, 2, GID)
    assert ros2.decode_attachment(raw[:16] + b"\x18" + GID + b"\x00" * 8) is None   # 24 bytes
    assert ros2.decode_attachment(raw[:-1]) is None
    with pytest.raises(ValueError, match="16 bytes"):
        ros2.encode_attachment(1, 2, GID[:8])
    with pytest.raises(ValueError, match="int64"):
        ros2.encode_attachment(2**63, 2, GID)


def test_an_attachment_sequence_counts_from_one_with_one_gid():
    seq = ros2.AttachmentSequence()
    first, second = (ros2.decode_attachment(seq.next()) for _ in range(2))
    assert (first.sequence_number, second.sequence_number) == (1, 2)
    assert first.source_gid == second.source_gid == seq.gid and len(seq.gid) == 16
    assert 0 < second.source_timestamp_ns - first.source_timestamp_ns < 10**9
    assert ros2.AttachmentSequence().gid != seq.gid
    assert ros2.decode_attachment(ros2.AttachmentSequence(GID).next(5)) == (1, 5, GID)


# Keys, against rmw_zenoh's docs/design.md and zenoh-plugin-ros2dds ---------------------------

STRING = ros2.MessageType("std_msgs/msg/String", ros2.dds_type_name("std_msgs/msg/String"),
                          JAZZY.hash_rihs01("std_msgs/msg/String"))


def test_rmw_zenoh_keys_are_those_of_its_design_md():
    # rmw_zenoh docs/design.md, "Topic and Service name mapping to Zenoh key expressions":
    #   `chatter` topic (with `ROS_DOMAIN_ID=0` by default):
    #   0/chatter/std_msgs::msg::dds_::String_/RIHS01_df668c740482bbd48fb39d76a70dfd4bd59db1288021743503259e948f6b1a18
    #   `chatter` topic, using `/robot1` as a namespace:
    #   0/robot1/chatter/std_msgs::msg::dds_::String_/RIHS01_df668c740482bbd48fb39d76a70dfd4bd59db1288021743503259e948f6b1a18  # noqa: E501
    # The hash there is the one rosbags computes (REP-2016), so its hashes of our types are too.
    assert ros2.rmw_zenoh_key(0, ros2.fully_qualified_name("chatter"), STRING) == (
        "0/chatter/std_msgs::msg::dds_::String_/"
        "RIHS01_df668c740482bbd48fb39d76a70dfd4bd59db1288021743503259e948f6b1a18")
    assert ros2.rmw_zenoh_key(0, ros2.fully_qualified_name("chatter", "/robot1"), STRING) == (
        "0/robot1/chatter/std_msgs::msg::dds_::String_/"
        "RIHS01_df668c740482bbd48fb39d76a70dfd4bd59db1288021743503259e948f6b1a18")


@pytest.mark.parametrize("store_name", ["ros2_iron", "ros2_jazzy", "ros2_kilted", "latest"])
def test_our_type_hashes_and_dds_names_are_those_of_the_definitions(store_name):
    ts = get_typestore(Stores(store_name))
    for t in (ros2.TWIST, ros2.TWIST_STAMPED, ros2.POSE_STAMPED):
        assert t.type_hash == ts.hash_rihs01(t.name)
        assert t.dds_name == ros2.dds_type_name(t.name)
    assert ros2.TWIST.dds_name == "geometry_msgs::msg::dds_::Twist_"


def test_the_topics_of_a_robot_in_both_formats():
    rmw = ros2.Ros2Topics(format="rmw_zenoh", domain_id=7, namespace="robot3")
    assert rmw.cmd_vel_key == ("7/robot3/cmd_vel/geometry_msgs::msg::dds_::Twist_/"
                               "RIHS01_9c45bf16fe0983d80e3cfe750d6835843d265a9a6c46bd2e609fcddde6fb8d2a")
    assert rmw.pose_key == ("7/robot3/pose/geometry_msgs::msg::dds_::PoseStamped_/"
                            "RIHS01_10f3786d7d40fd2b54367835614bff85d4ad3b5dab62bf8bca0cc232d73b4cd8")
    assert rmw.needs_attachment and isinstance(rmw.attachments(), ros2.AttachmentSequence)
    # zenoh-plugin-ros2dds, ros2_name_to_key_expr: the bridge's namespace without its leading
    # '/', then the ROS name without its leading '/'; the domain is not in the key.
    dds = ros2.Ros2Topics(format="ros2dds", domain_id=7, namespace="/robot3")
    assert (dds.cmd_vel_key, dds.pose_key) == ("robot3/cmd_vel", "robot3/pose")
    assert not dds.needs_attachment and dds.attachments() is None
    assert ros2.Ros2Topics(format="ros2dds").cmd_vel_key == "cmd_vel"


def test_topic_names_follow_ros_rules():
    assert ros2.fully_qualified_name("cmd_vel", "") == "/cmd_vel"
    assert ros2.fully_qualified_name("cmd_vel", "/a/b/") == "/a/b/cmd_vel"
    assert ros2.fully_qualified_name("/mocap/robot3/pose", "robot3") == "/mocap/robot3/pose"
    topics = ros2.Ros2Topics(namespace="robot3", cmd_vel_topic="base/cmd_vel",
                             pose_topic="/vrpn/robot3/pose")
    assert topics.cmd_vel_key.startswith("0/robot3/base/cmd_vel/geometry_msgs::msg::dds_::Twist_/")
    assert topics.pose_key.startswith("0/vrpn/robot3/pose/geometry_msgs::msg::dds_::PoseStamped_/")
    for bad in ("", "cmd vel", "cmd_vel/", "a//b", "3robot/cmd_vel", "~/cmd_vel", "cmd_vel/**",
                "cmd_vel$"):
        with pytest.raises(ValueError):
            ros2.fully_qualified_name(bad, "robot3")
    with pytest.raises(ValueError, match="namespace"):
        ros2.fully_qualified_name("cmd_vel", "robot 3")


def test_topics_refuse_unknown_formats_types_and_domains():
    with pytest.raises(ValueError, match="format"):
        ros2.Ros2Topics(format="dds")
    with pytest.raises(ValueError, match="unknown types"):
        ros2.Ros2Topics(type_hashes={"std_msgs/msg/String": "RIHS01_00"})
    with pytest.raises(ValueError, match="domain_id"):
        ros2.Ros2Topics(domain_id=-1)
    humble = ros2.Ros2Topics(type_hashes={"geometry_msgs/msg/Twist": ros2.TYPE_HASH_NOT_SUPPORTED})
    assert humble.cmd_vel_key == "0/cmd_vel/geometry_msgs::msg::dds_::Twist_/TypeHashNotSupported"
    assert humble.pose_key.endswith(ros2.POSE_STAMPED.type_hash)


# Liveliness tokens, against rmw_zenoh's docs/design.md ------------------------------------

def test_liveliness_tokens_are_those_of_rmw_zenoh_design_md():
    # design.md, "Graph Cache", examples using the demo_nodes_cpp package:
    #   `listener` node:
    #   @ros2_lv/2/aac3178e146ba6f1fc6e6a4085e77f21/0/0/NN/%/%/listener
    #   `listener` node's subscription on `chatter` topic:
    #   @ros2_lv/2/aac3178e146ba6f1fc6e6a4085e77f21/0/10/MS/%/%/listener/%chatter/std_msgs::msg::dds_::String_/RIHS01_df66.../::,10:,:,:,,  # noqa: E501
    #   `talker` node's publisher on `chatter` topic:
    #   @ros2_lv/2/8b20917502ee955ac4476e0266340d5c/0/10/MP/%/%/talker/%chatter/std_msgs::msg::dds_::String_/RIHS01_df66.../::,7:,:,:,,  # noqa: E501
    assert ros2.rmw_zenoh_node_token(2, "aac3178e146ba6f1fc6e6a4085e77f21", 0, "/", "listener") \
        == "@ros2_lv/2/aac3178e146ba6f1fc6e6a4085e77f21/0/0/NN/%/%/listener"
    assert ros2.rmw_zenoh_endpoint_token(
        "MS", 2, "aac3178e146ba6f1fc6e6a4085e77f21", 0, 10, "/", "listener", "/chatter", STRING,
        ros2.qos_keyexpr(depth=10)) == (
        "@ros2_lv/2/aac3178e146ba6f1fc6e6a4085e77f21/0/10/MS/%/%/listener/%chatter/"
        "std_msgs::msg::dds_::String_/"
        "RIHS01_df668c740482bbd48fb39d76a70dfd4bd59db1288021743503259e948f6b1a18/::,10:,:,:,,")
    assert ros2.rmw_zenoh_endpoint_token(
        "MP", 2, "8b20917502ee955ac4476e0266340d5c", 0, 10, "", "talker", "/chatter", STRING,
        ros2.qos_keyexpr(depth=7)) == (
        "@ros2_lv/2/8b20917502ee955ac4476e0266340d5c/0/10/MP/%/%/talker/%chatter/"
        "std_msgs::msg::dds_::String_/"
        "RIHS01_df668c740482bbd48fb39d76a70dfd4bd59db1288021743503259e948f6b1a18/::,7:,:,:,,")


def test_a_namespaced_publisher_token_and_the_qos_fields():
    token = ros2.rmw_zenoh_endpoint_token(
        "MP", 0, "1f", 0, 1, "robot3", "dgvf_agent_3", "/robot3/cmd_vel", ros2.TWIST,
        ros2.qos_keyexpr("best_effort", "volatile", 1))
    assert token == ("@ros2_lv/0/1f/0/1/MP/%/%robot3/dgvf_agent_3/%robot3%cmd_vel/"
                     f"geometry_msgs::msg::dds_::Twist_/{ros2.TWIST.type_hash}/2::,1:,:,:,,")
    # rmw_zenoh's defaults (reliable, volatile, keep_last 42) leave their fields empty.
    assert ros2.qos_keyexpr("reliable", "volatile", 42) == "::,:,:,:,,"
    assert ros2.qos_keyexpr("best_effort", "transient_local", 5) == "2:1:,5:,:,:,,"
    with pytest.raises(ValueError, match="kind"):
        ros2.rmw_zenoh_endpoint_token("NN", 0, "1f", 0, 1, "", "n", "/t", ros2.TWIST, "::,:,:,:,,")


# The agent's and the plant's calls ---------------------------------------------------------

@pytest.mark.parametrize("stamped", [False, True])
def test_an_agent_command_reads_in_rosbags_and_back(stamped):
    topics = ros2.Ros2Topics(namespace="robot3", cmd_vel_stamped=stamped, frame_id="robot3")
    raw = topics.encode_twist(0.4, -0.25, vz=0.1, t=12.5)
    assert topics.decode_twist(raw) == ros2.Twist((0.4, 0.0, 0.1), (0.0, 0.0, -0.25))
    if stamped:
        assert "TwistStamped_" in topics.cmd_vel_key
        msg = JAZZY.deserialize_cdr(raw, "geometry_msgs/msg/TwistStamped")
        assert rb_stamp(msg.header) == (12, 500_000_000) and msg.header.frame_id == "robot3"
        msg = msg.twist
        assert topics.decode_twist(ros2.encode_twist((1, 0, 0), (0, 0, 0))) is None
    else:
        msg = JAZZY.deserialize_cdr(raw, "geometry_msgs/msg/Twist")
    assert rb_vector(msg.linear) == (0.4, 0.0, 0.1) and rb_vector(msg.angular) == (0.0, 0.0, -0.25)


def test_a_plant_pose_reads_in_rosbags_and_back():
    topics = ros2.Ros2Topics(format="ros2dds", namespace="robot3", frame_id="mocap")
    raw = topics.encode_pose_stamped(100.25, 1.0, -2.0, 0.0, 2.5)
    msg = JAZZY.deserialize_cdr(raw, "geometry_msgs/msg/PoseStamped")
    assert rb_stamp(msg.header) == (100, 250_000_000) and msg.header.frame_id == "mocap"
    q = msg.pose.orientation
    assert math.isclose(2 * math.atan2(q.z, q.w), 2.5) and q.x == q.y == 0.0
    pose = topics.decode_pose_stamped(raw)
    assert pose.position == (1.0, -2.0, 0.0) and math.isclose(pose.yaw, 2.5)
    assert pose.stamp.to_seconds() == 100.25 and pose.finite
    assert topics.decode_pose_stamped(raw[:-1]) is None


def test_the_module_imports_nothing_heavy():
    import subprocess
    import sys

    code = ("import sys, dgvf.runtime.ros2\n"
            "print(','.join(sorted(m for m in sys.modules if m.split('.')[0] in "
            "('zenoh', 'numpy', 'msgspec', 'sympy', 'rerun', 'rosbags'))))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == ""


def test_every_key_and_token_is_a_canonical_zenoh_key_expression():
    import zenoh

    keys = []
    for fmt in ros2.FORMATS:
        for namespace in ("", "robot3", "/fleet/robot3"):
            topics = ros2.Ros2Topics(format=fmt, domain_id=3, namespace=namespace,
                                     cmd_vel_stamped=namespace == "robot3")
            keys += [topics.cmd_vel_key, topics.pose_key]
    keys.append(ros2.rmw_zenoh_node_token(0, "1f2e", 0, "/fleet/robot3", "agent"))
    keys.append(ros2.rmw_zenoh_endpoint_token(
        "MP", 0, "1f2e", 0, 1, "/fleet/robot3", "agent", "/fleet/robot3/cmd_vel", ros2.TWIST,
        ros2.qos_keyexpr()))
    for key in keys:
        assert str(zenoh.KeyExpr(key)) == key
