"""ROS bag reading and writing: round trips in all three formats, the bulk decoder against
rosbags' own deserializer, the real Vicon/T265 bag, and the errors a user can meet."""

from __future__ import annotations

import shutil
from fractions import Fraction
from pathlib import Path

import numpy as np
import pytest

from mimic.errors import RecordingError
from mimic.recording.model import BodyTrack
from mimic.recording.rosbag import SUPPORTED_TYPES, bag_topics, read_bag
from mimic.recording.rosbag_layout import decode_poses, encode_poses
from mimic.recording.rosbag_raw import Ros2Storage
from mimic.recording.rosbag_write import seconds_to_stamp, write_bag
from tests.helpers.rosbag import (
    REAL_BAG,
    STORES,
    T265,
    VICON,
    assert_same_as_rosbags,
    rosbags_reference,
    standard_message,
)

FORMATS = [("ros1", "s.bag"), ("ros2", "s_db3"), ("ros2", "s.db3"), ("ros2-mcap", "s.mcap")]


# ---------------------------------------------------------------------------------------------
# helpers


def stamped_tracks(seed: int = 0, n: tuple[int, ...] = (150, 97)) -> tuple[list, list]:
    """Tracks whose stamps are exact integer nanoseconds at a 1.7e9 s epoch, plus those ints."""
    rng = np.random.default_rng(seed)
    tracks, stamps = [], []
    for k, count in enumerate(n):
        ns = 1_700_000_000 * 10**9 + k * 1_234_567 + np.cumsum(rng.integers(1, 20_000_000, count))
        sec, nsec = np.divmod(ns, 10**9)
        q = rng.normal(size=(count, 4))
        q /= np.linalg.norm(q, axis=1, keepdims=True)
        name = f"/mocap_node/Body{k}/Odom"
        tracks.append(
            BodyTrack(name, sec + nsec * 1e-9, rng.normal(0, 2, (count, 3)), q, topic=name)
        )
        stamps.append(ns)
    return tracks, stamps


# ---------------------------------------------------------------------------------------------
# round trips


@pytest.mark.parametrize("msgtype", SUPPORTED_TYPES)
@pytest.mark.parametrize(("fmt", "name"), FORMATS)
def test_round_trip_exact(tmp_path: Path, fmt: str, name: str, msgtype: str) -> None:
    tracks, stamps = stamped_tracks()
    path = tmp_path / name
    write_bag(path, tracks, fmt=fmt, msgtype=msgtype, frame_id="world")
    expected_fmt = {"ros1": "ros1", "ros2": "ros2-sqlite3", "ros2-mcap": "ros2-mcap"}[fmt]

    rec = read_bag(path)
    assert rec.format == expected_fmt and rec.names() == [t.topic for t in tracks]
    ref = rosbags_reference(path)
    for tr, ns in zip(tracks, stamps, strict=True):
        got = rec[tr.topic]
        assert got.msgtype == msgtype and got.format == expected_fmt and got.source == str(path)
        # rosbags sees each float stamp rounded to the nearest nanosecond (exact arithmetic) ...
        exact = [round(Fraction(float(t)) * 10**9) for t in tr.times]
        np.testing.assert_array_equal(ref[tr.topic]["ns"], exact)
        assert np.abs(ref[tr.topic]["ns"] - ns).max() < 250  # float64 resolution at 1.7e9 s
        assert set(ref[tr.topic]["frame"]) == {"world"}
        # ... and we read back exactly the same floats and poses.
        np.testing.assert_array_equal(got.times, tr.times)
        np.testing.assert_array_equal(got.positions, tr.positions)
        np.testing.assert_array_equal(got.orientations, tr.orientations)
    assert_same_as_rosbags(rec, ref)
    assert bag_topics(path) == sorted((t.topic, msgtype, len(t)) for t in tracks)
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]  # no temp leftovers


@pytest.mark.parametrize(("fmt", "name"), FORMATS)
def test_fast_engine_handles_our_bags_and_equals_rosbags_engine(
    tmp_path: Path, fmt: str, name: str
) -> None:
    tracks, _ = stamped_tracks(seed=3, n=(400, 300, 5))
    path = tmp_path / name
    write_bag(path, tracks, fmt=fmt)
    fast = read_bag(path, engine="fast")  # would raise if it needed the fallback
    slow = read_bag(path, engine="rosbags")
    for topic in fast.bodies:
        for attr in ("times", "positions", "orientations"):
            np.testing.assert_array_equal(getattr(fast[topic], attr), getattr(slow[topic], attr))


def test_stamps_to_nanoseconds_at_epoch() -> None:
    ns = np.array([1_700_000_000_999_999_999, 1_700_000_001_000_000_000, 5, 0, 123_456_789_012])
    sec, nsec = np.divmod(ns, 10**9)
    t = sec + nsec * 1e-9
    s2, n2 = seconds_to_stamp(t)
    # float64 at 1.7e9 s resolves ~0.24 us; the conversion must stay within that.
    assert np.all(np.abs((s2 - sec) * 10**9 + (n2 - nsec)) <= 240)
    assert np.all((n2 >= 0) & (n2 < 10**9))
    np.testing.assert_array_equal(s2[2:], sec[2:])
    np.testing.assert_array_equal(n2[2:], nsec[2:])


@pytest.mark.parametrize(("fmt", "name"), [("ros1", "r.bag"), ("ros2-mcap", "r.mcap")])
def test_record_times_and_stamp_order(tmp_path: Path, fmt: str, name: str) -> None:
    """Bag time = record_times; messages written in record order; read sorted by stamp."""
    n = 50
    stamps = 1.7e9 + np.arange(n) / 100.0
    stamps[[10, 11]] = stamps[[11, 10]]  # a burst delivered out of stamp order
    record = 1.7e9 + 0.02 + np.arange(n) / 100.0
    tr = BodyTrack(
        "/b", stamps, np.arange(3 * n, dtype=float).reshape(n, 3), np.tile([0, 0, 0, 1.0], (n, 1))
    )
    path = tmp_path / name
    write_bag(path, [tr], fmt=fmt, record_times={"/b": record})
    ref = rosbags_reference(path)["/b"]
    rs, rn = seconds_to_stamp(record)
    np.testing.assert_array_equal(ref["record"], rs * 10**9 + rn)  # bag time is record time
    got = read_bag(path)["/b"]
    assert np.all(np.diff(got.times) > 0)  # sorted by header stamp
    np.testing.assert_array_equal(got.positions[10], tr.positions[11])
    np.testing.assert_allclose(got.times, np.sort(stamps), rtol=0, atol=1e-6)


def test_ros2_folder_overwrite_and_refusals(tmp_path: Path) -> None:
    tracks, _ = stamped_tracks(n=(20,))
    folder = tmp_path / "bagdir"
    write_bag(folder, tracks, fmt="ros2")
    write_bag(folder, tracks[:1], fmt="ros2-mcap")  # replaces the earlier bag folder
    assert read_bag(folder).format == "ros2-mcap"
    other = tmp_path / "notabag"
    other.mkdir()
    (other / "keep.txt").write_text("x")
    with pytest.raises(RecordingError, match="not a ROS 2 bag folder"):
        write_bag(other, tracks, fmt="ros2")
    assert (other / "keep.txt").exists()
    with pytest.raises(RecordingError, match="unknown bag format"):
        write_bag(tmp_path / "x.bag", tracks, fmt="ros3")
    with pytest.raises(RecordingError, match="cannot write sensor_msgs/msg/Imu"):
        write_bag(tmp_path / "x.bag", tracks, msgtype="sensor_msgs/msg/Imu")
    with pytest.raises(RecordingError, match=r"writes \.mcap"):
        write_bag(tmp_path / "x.db3", tracks, fmt="ros2-mcap")
    assert not (tmp_path / "x.bag").exists()


# ---------------------------------------------------------------------------------------------
# the bulk codec against rosbags' serializer / deserializer


@pytest.mark.parametrize("cdr", [False, True], ids=["ros1", "cdr"])
@pytest.mark.parametrize("msgtype", SUPPORTED_TYPES)
def test_bulk_decoder_equals_rosbags_on_mixed_string_lengths(msgtype: str, cdr: bool) -> None:
    """Frame ids of every length 0..8 (all CDR alignment cases), packed into one buffer."""
    store = STORES[cdr]
    ser = store.serialize_cdr if cdr else store.serialize_ros1
    des = store.deserialize_cdr if cdr else store.deserialize_ros1
    rng = np.random.default_rng(5)
    blobs, truth = [], []
    for i in range(40):
        sec, nsec = int(rng.integers(0, 2**31 - 1)), int(rng.integers(0, 10**9))
        pose = rng.normal(size=7)
        frame, child = "f" * (i % 9), "c" * ((i * 5) % 11)
        blobs.append(
            bytes(ser(standard_message(store, msgtype, sec, nsec, pose, frame, child), msgtype))
        )
        truth.append((sec, nsec, pose))
    lengths = np.array([len(b) for b in blobs])
    starts = np.concatenate([[3], 3 + np.cumsum(lengths)[:-1]])  # odd offset: unaligned
    buf = np.frombuffer(b"xyz" + b"".join(blobs), dtype=np.uint8)
    dec = decode_poses(buf, starts, lengths, msgtype, cdr)
    assert dec.ok.all()
    for i, blob in enumerate(blobs):
        msg = des(blob, msgtype)
        assert (dec.sec[i], dec.nanosec[i]) == (msg.header.stamp.sec, msg.header.stamp.nanosec)
        assert (dec.sec[i], dec.nanosec[i]) == truth[i][:2]
        np.testing.assert_array_equal(dec.poses[i], truth[i][2])
    # a message one byte short or long is refused (left to rosbags), never misread
    dec = decode_poses(buf, starts, lengths - 1, msgtype, cdr)
    assert not dec.ok.any()


@pytest.mark.parametrize("cdr", [False, True], ids=["ros1", "cdr"])
@pytest.mark.parametrize("msgtype", SUPPORTED_TYPES)
def test_bulk_encoder_equals_rosbags_serializer(msgtype: str, cdr: bool) -> None:
    store = STORES[cdr]
    ser = store.serialize_cdr if cdr else store.serialize_ros1
    rng = np.random.default_rng(2)
    sec = rng.integers(0, 2**31 - 1, 6)
    nsec = rng.integers(0, 10**9, 6)
    poses = rng.normal(size=(6, 7))
    rows = encode_poses(msgtype, cdr, sec, nsec, poses, "map", "TrashPickup", seq_start=7)
    for i in range(6):
        msg = standard_message(
            store, msgtype, int(sec[i]), int(nsec[i]), poses[i], "map", "TrashPickup"
        )
        if not cdr:
            msg.header.seq = 7 + i
        if msgtype.endswith(("Odometry", "PoseWithCovarianceStamped")):
            msg.pose.covariance[:] = 0.0
        if msgtype.endswith("Odometry"):
            zero = store.types["geometry_msgs/msg/Vector3"](x=0.0, y=0.0, z=0.0)
            msg.twist.twist.linear = msg.twist.twist.angular = zero
            msg.twist.covariance[:] = 0.0
        assert rows[i].tobytes() == bytes(ser(msg, msgtype))


def test_fallback_decodes_what_the_bulk_decoder_refuses(tmp_path: Path) -> None:
    """Big-endian CDR messages (legal, rare) go through rosbags' deserializer, mixed in."""
    from rosbags.rosbag2 import Writer

    store = STORES[True]
    mt = "geometry_msgs/msg/PoseStamped"
    path = tmp_path / "mixed"
    truth = []
    with Writer(path, version=9) as writer:
        conn = writer.add_connection("/p", mt, typestore=store)
        for i in range(20):
            pose = np.arange(7) + i
            msg = standard_message(store, mt, 1_700_000_000 + i, 500, pose, "w" * (i % 3), "")
            data = store.serialize_cdr(msg, mt, little_endian=i % 4 != 0)
            writer.write(conn, (1_700_000_000 + i) * 10**9, bytes(data))
            truth.append(pose)
    raw = Ros2Storage(path).collect({"/p"})["/p"]
    dec = decode_poses(raw.buf, raw.starts, raw.lengths, mt, cdr=True)
    np.testing.assert_array_equal(np.flatnonzero(~dec.ok), [0, 4, 8, 12, 16])  # big-endian ones
    rec = read_bag(path)["/p"]
    np.testing.assert_array_equal(np.hstack([rec.positions, rec.orientations]), truth)
    np.testing.assert_array_equal(rec.times, 1_700_000_000 + np.arange(20) + 500e-9)


@pytest.mark.parametrize("cdr", [False, True], ids=["ros1", "cdr"])
@pytest.mark.parametrize("msgtype", SUPPORTED_TYPES)
def test_bulk_decoder_on_message_heads(msgtype: str, cdr: bool) -> None:
    """Messages with their tail (covariances, twist) cut off decode as the whole ones do."""
    from mimic.recording.rosbag_layout import POSE_LAYOUTS

    store = STORES[cdr]
    ser = store.serialize_cdr if cdr else store.serialize_ros1
    tail = POSE_LAYOUTS[msgtype].tail
    rng = np.random.default_rng(8)
    blobs = [
        bytes(
            ser(
                standard_message(
                    store, msgtype, 1_700_000_000 + i, 7 * i, rng.normal(size=7), "m" * i, "c" * i
                ),
                msgtype,
            )
        )
        for i in range(12)
    ]
    heads = [b[: len(b) - tail] for b in blobs]
    whole_len = np.array([len(b) for b in blobs])
    head_len = whole_len - tail
    whole = decode_poses(
        np.frombuffer(b"".join(blobs), np.uint8),
        np.concatenate([[0], np.cumsum(whole_len)[:-1]]),
        whole_len,
        msgtype,
        cdr,
    )
    hbuf = np.frombuffer(b"".join(heads), np.uint8)
    hstarts = np.concatenate([[0], np.cumsum(head_len)[:-1]])
    dec = decode_poses(hbuf, hstarts, head_len, msgtype, cdr, dropped=tail)
    assert whole.ok.all() and dec.ok.all()
    np.testing.assert_array_equal(dec.poses, whole.poses)
    np.testing.assert_array_equal(dec.sec, whole.sec)
    np.testing.assert_array_equal(dec.nanosec, whole.nanosec)
    if tail:  # a head that is not exactly the message minus its tail is refused
        assert not decode_poses(hbuf, hstarts, head_len, msgtype, cdr, dropped=tail - 8).ok.any()
        assert not decode_poses(hbuf, hstarts, head_len - 1, msgtype, cdr, dropped=tail).ok.any()
    with pytest.raises(ValueError, match="dropped"):
        decode_poses(hbuf, hstarts, head_len, msgtype, cdr, dropped=tail + 1)


@pytest.mark.parametrize("fetch", ["arrow", "sqlite3-module"])
def test_sqlite_heads_mixed_types_and_refused_messages(
    tmp_path: Path, fetch: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    """The SQL path reads message heads only; odd messages are re-read whole for rosbags.

    Three topics of three types (different tails, so the query cuts per topic), frame ids of
    varying length, and big-endian Odometry messages that the bulk decoder refuses; through
    the ADBC driver's Arrow fetch and through the sqlite3 module (the fallback) alike.
    """
    from rosbags.rosbag2 import Writer

    from mimic.recording import rosbag_raw

    if fetch == "arrow":
        assert rosbag_raw._adbc_sqlite(), "adbc-driver-sqlite is a dependency"
    else:
        monkeypatch.setattr(rosbag_raw, "_adbc_sqlite", lambda: False)

    from mimic.recording.rosbag_layout import POSE_LAYOUTS

    store = STORES[True]
    topics = {
        "/odom": "nav_msgs/msg/Odometry",
        "/pose": "geometry_msgs/msg/PoseStamped",
        "/cov": "geometry_msgs/msg/PoseWithCovarianceStamped",
    }
    path = tmp_path / "heads"
    rng = np.random.default_rng(11)
    truth: dict[str, list] = {t: [] for t in topics}
    with Writer(path, version=9) as writer:
        conns = {t: writer.add_connection(t, mt, typestore=store) for t, mt in topics.items()}
        for i in range(30):
            for topic, mt in topics.items():
                pose = rng.normal(size=7)
                msg = standard_message(
                    store, mt, 1_700_000_000 + i, 3 * i, pose, "f" * (i % 5), "k"
                )
                little = not (topic == "/odom" and i % 7 == 3)
                data = store.serialize_cdr(msg, mt, little_endian=little)
                writer.write(conns[topic], (1_700_000_000 + i) * 10**9 + 11, bytes(data))
                truth[topic].append(pose)
    db3 = next(path.glob("*.db3"))
    tails = {t: POSE_LAYOUTS[mt].tail for t, mt in topics.items()}
    for bag in (path, db3):
        raw = Ros2Storage(bag).collect(set(topics), tails)
        whole = Ros2Storage(bag).collect(set(topics))
        for topic in topics:
            assert raw[topic].dropped == tails[topic] and whole[topic].dropped == 0
            np.testing.assert_array_equal(raw[topic].lengths + tails[topic], whole[topic].lengths)
            np.testing.assert_array_equal(raw[topic].record_ns, whole[topic].record_ns)
        with pytest.raises(ValueError, match="heads only"):
            raw["/odom"].message(0)
        rec = read_bag(bag, engine="fast")
        assert_same_as_rosbags(rec, rosbags_reference(path))
        for topic in topics:
            got = np.hstack([rec[topic].positions, rec[topic].orientations])
            np.testing.assert_array_equal(got, truth[topic])
        one = read_bag(bag, ["/odom"], engine="fast")["/odom"]  # single-topic query
        np.testing.assert_array_equal(one.positions, rec["/odom"].positions)


def test_sqlite_overflow_rows(tmp_path: Path) -> None:
    """A message too big for its SQLite page (overflow pages) is read like any other."""
    from rosbags.rosbag2 import Writer

    store = STORES[True]
    mt = "geometry_msgs/msg/PoseStamped"
    path = tmp_path / "big"
    with Writer(path, version=9) as writer:
        conn = writer.add_connection("/p", mt, typestore=store)
        for i in range(10):
            frame = "x" * (6000 if i == 4 else 3)
            msg = standard_message(store, mt, 1_700_000_000 + i, 0, np.arange(7.0) + i, frame, "")
            writer.write(conn, (1_700_000_000 + i) * 10**9, bytes(store.serialize_cdr(msg, mt)))
    rec = read_bag(path, engine="fast")
    assert_same_as_rosbags(rec, rosbags_reference(path))
    np.testing.assert_array_equal(rec["/p"].positions[:, 0], np.arange(10.0))


# ---------------------------------------------------------------------------------------------
# the real bag (Vicon TransformStamped + RealSense T265 Odometry + two Imu topics)


def test_real_bag_topics(real_dir: Path) -> None:
    assert bag_topics(real_dir / REAL_BAG) == [
        ("/camera/accel/sample", "sensor_msgs/msg/Imu", 74),
        ("/camera/gyro/sample", "sensor_msgs/msg/Imu", 231),
        (T265, "nav_msgs/msg/Odometry", 228),
        (VICON, "geometry_msgs/msg/TransformStamped", 57),
    ]


@pytest.mark.parametrize("engine", ["auto", "fast"])
def test_real_bag_equals_rosbags(real_dir: Path, engine: str) -> None:
    path = real_dir / REAL_BAG
    rec = read_bag(path, engine=engine)  # Imu topics are not pose topics: skipped
    assert rec.names() == [T265, VICON] and rec.format == "ros1"
    ref = rosbags_reference(path)
    assert_same_as_rosbags(rec, ref)
    vicon, odom = rec[VICON], rec[T265]
    assert len(vicon) == 57 and len(odom) == 228
    assert vicon.msgtype == "geometry_msgs/msg/TransformStamped"
    assert np.all(vicon.orientations[:, 3] < 0)  # kept as recorded, not flipped
    np.testing.assert_allclose(np.linalg.norm(vicon.orientations, axis=1), 1.0, atol=1e-6)
    # header stamps, not record time: the Vicon stamps lag the bag clock by about 0.295 s
    lag = (ref[VICON]["record"] - ref[VICON]["ns"]) * 1e-9
    assert 0.25 < np.median(lag) < 0.35
    np.testing.assert_allclose(np.median(np.diff(vicon.times)), 0.02, rtol=0.2)  # 50 Hz
    np.testing.assert_allclose(np.median(np.diff(odom.times)), 0.005, rtol=0.2)  # 200 Hz
    assert np.ptp(vicon.positions, axis=0).max() < 0.05  # nearly static (13 mm)


def test_real_bag_topic_selection_and_errors(real_dir: Path) -> None:
    path = real_dir / REAL_BAG
    assert read_bag(path, [VICON]).names() == [VICON]
    with pytest.raises(
        RecordingError, match=r"sensor_msgs/msg/Imu.*supported: nav_msgs/msg/Odometry"
    ):
        read_bag(path, ["/camera/gyro/sample"])
    with pytest.raises(RecordingError) as err:
        read_bag(path, ["/vicon/other"])
    assert "no topic '/vicon/other'" in str(err.value)
    assert VICON in str(err.value) and T265 in str(err.value)  # lists what is there
    assert err.value.path == str(path)


# ---------------------------------------------------------------------------------------------
# bad input


def test_missing_and_not_a_bag(tmp_path: Path) -> None:
    with pytest.raises(RecordingError, match="no such file"):
        read_bag(tmp_path / "nope.bag")
    with pytest.raises(RecordingError, match="no metadata.yaml"):
        read_bag(tmp_path)
    (tmp_path / "x.txt").write_text("hello")
    with pytest.raises(RecordingError, match="not a ROS bag"):
        read_bag(tmp_path / "x.txt")
    (tmp_path / "zero.bag").write_bytes(b"")
    with pytest.raises(RecordingError, match="empty"):
        read_bag(tmp_path / "zero.bag")
    (tmp_path / "junk.bag").write_bytes(b"#ROSBAG V1.2\n" + bytes(100))
    with pytest.raises(RecordingError, match="junk.bag: corrupt or truncated"):
        read_bag(tmp_path / "junk.bag")


@pytest.mark.parametrize(
    ("fmt", "name"), [("ros1", "t.bag"), ("ros2", "t.db3"), ("ros2-mcap", "t.mcap")]
)
def test_truncated_bag(tmp_path: Path, fmt: str, name: str) -> None:
    tracks, _ = stamped_tracks(n=(300,))
    path = tmp_path / name
    write_bag(path, tracks, fmt=fmt)
    cut = tmp_path / f"cut_{name}"
    cut.write_bytes(path.read_bytes()[: path.stat().st_size // 2])
    with pytest.raises(RecordingError, match="corrupt or truncated ROS bag") as err:
        read_bag(cut)
    assert err.value.path == str(cut)
    with pytest.raises(RecordingError, match="corrupt or truncated"):
        bag_topics(cut)


@pytest.mark.parametrize(
    ("fmt", "name"), [("ros1", "e.bag"), ("ros2", "e_db3"), ("ros2-mcap", "e.mcap")]
)
def test_empty_bag(tmp_path: Path, fmt: str, name: str) -> None:
    empty = BodyTrack("/mocap_node/Bottle/Odom", [], np.zeros((0, 3)), np.zeros((0, 4)))
    path = tmp_path / name
    write_bag(path, [empty], fmt=fmt)
    assert bag_topics(path) == [("/mocap_node/Bottle/Odom", "nav_msgs/msg/Odometry", 0)]
    with pytest.raises(RecordingError, match="no messages"):
        read_bag(path)
    with pytest.raises(RecordingError, match="no messages"):
        read_bag(path, ["/mocap_node/Bottle/Odom"])
    shutil.rmtree(path) if path.is_dir() else path.unlink()
    write_bag(path, [], fmt=fmt)  # no topics at all
    with pytest.raises(RecordingError, match="bag has no messages"):
        read_bag(path)


# ---------------------------------------------------------------------------------------------
# bags written by other tools' options: compression, several connections per topic


def _rows(cdr: bool, n: int, seed: int, frame: str = "world") -> np.ndarray:
    rng = np.random.default_rng(seed)
    sec = 1_700_000_000 + np.arange(n) // 100
    nsec = (np.arange(n) % 100) * 10_000_000 + seed
    return encode_poses(
        "nav_msgs/msg/Odometry", cdr, sec, nsec, rng.normal(size=(n, 7)), frame, "b"
    )


@pytest.mark.parametrize("compression", ["none", "lz4", "bz2"])
def test_ros1_compressed_chunks_and_two_connections_per_topic(
    tmp_path: Path, compression: str
) -> None:
    from rosbags.rosbag1 import Writer

    path = tmp_path / f"{compression}.bag"
    mt = "nav_msgs/msg/Odometry"
    writer = Writer(path)
    if compression != "none":
        writer.set_compression(getattr(Writer.CompressionFormat, compression.upper()))
    a, b, c = _rows(False, 900, 1, "w"), _rows(False, 900, 2, "world_frame"), _rows(False, 300, 3)
    with writer:
        c1 = writer.add_connection("/odom", mt, typestore=STORES[False], callerid="/node_a")
        c2 = writer.add_connection("/odom", mt, typestore=STORES[False], callerid="/node_b")
        c3 = writer.add_connection("/other", mt, typestore=STORES[False])
        for i in range(900):
            t = 1_700_000_000 * 10**9 + i * 10_000_000
            writer.write(c1, t, a[i].tobytes())
            writer.write(c2, t + 1, b[i].tobytes())
            if i % 3 == 0:
                writer.write(c3, t + 2, c[i // 3].tobytes())
    rec = read_bag(path, engine="fast")
    assert len(rec["/odom"]) == 1800 and len(rec["/other"]) == 300
    assert_same_as_rosbags(rec, rosbags_reference(path))


@pytest.mark.parametrize(
    ("storage", "mode"), [("mcap", "STORAGE"), ("sqlite3", "MESSAGE"), ("sqlite3", "FILE")]
)
def test_ros2_compressed(tmp_path: Path, storage: str, mode: str) -> None:
    from rosbags.rosbag2 import CompressionFormat, CompressionMode, StoragePlugin, Writer

    path = tmp_path / f"{storage}_{mode}"
    writer = Writer(path, version=9, storage_plugin=getattr(StoragePlugin, storage.upper()))
    writer.set_compression(getattr(CompressionMode, mode), CompressionFormat.ZSTD)
    rows = _rows(True, 600, 4)
    with writer:
        conn = writer.add_connection("/odom", "nav_msgs/msg/Odometry", typestore=STORES[True])
        for i in range(600):
            writer.write(conn, 1_700_000_000 * 10**9 + i * 10_000_000, rows[i].tobytes())
    rec = read_bag(path)  # zstd chunks in the fast path; compressed sqlite via rosbags
    assert len(rec["/odom"]) == 600
    assert_same_as_rosbags(rec, rosbags_reference(path))
    if storage == "mcap":
        read_bag(path, engine="fast")


def test_garbage_bag_error_is_one_short_line(tmp_path: Path) -> None:
    """A file of binary junk named .bag: the error names the file and stays readable."""
    bad = tmp_path / "junk.bag"
    bad.write_bytes(bytes(range(256)) * 12)
    with pytest.raises(RecordingError) as info:
        read_bag(bad)
    text = str(info.value)
    assert str(bad) in text and "\n" not in text and len(text) < 300
