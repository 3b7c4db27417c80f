"""The ROS 2 sqlite3 fast path (SQL heads through ADBC into Arrow, bulk CDR decode) against
rosbags' reader and deserializer, on files written here and on the real recording converted to
ROS 2 sqlite3 by rosbags; its shortcuts (topic id packed into the record time, one gather per
field for messages of one layout) against the general path; and damaged files."""

from __future__ import annotations

import shutil
import sqlite3
from pathlib import Path

import numpy as np
import pytest

from mimic.errors import RecordingError
from mimic.recording import rosbag_raw
from mimic.recording.rosbag import read_bag
from mimic.recording.rosbag_layout import POSE_LAYOUTS, _decode_uniform, decode_poses
from tests.helpers.rosbag import (
    REAL_BAG,
    STORES,
    T265,
    VICON,
    assert_same_as_rosbags,
    rosbags_reference,
    standard_message,
)

ODOM = "nav_msgs/msg/Odometry"
POSE = "geometry_msgs/msg/PoseStamped"
TF = "geometry_msgs/msg/TransformStamped"
COV = "geometry_msgs/msg/PoseWithCovarianceStamped"
IMU = "sensor_msgs/msg/Imu"


def _write_mixed(path: Path, n: int = 40) -> dict[str, str]:
    """A ROS 2 sqlite3 bag: four pose types plus an Imu topic, frame ids of 0..6 characters
    (one topic with one frame id throughout), record times that run against the stamps."""
    from rosbags.rosbag2 import Writer

    store = STORES[True]
    topics = {"/odom": ODOM, "/pose": POSE, "/tf": TF, "/cov": COV, "/imu": IMU}
    rng = np.random.default_rng(3)
    with Writer(path, version=9) as writer:
        conns = {t: writer.add_connection(t, mt, typestore=store) for t, mt in topics.items()}
        for i in range(n):
            for k, (topic, mt) in enumerate(topics.items()):
                sec, nsec = 1_700_000_000 + i, int(rng.integers(0, 10**9))
                if mt == IMU:
                    msg = store.types[IMU](
                        header=store.types["std_msgs/msg/Header"](
                            stamp=store.types["builtin_interfaces/msg/Time"](sec=sec, nanosec=0),
                            frame_id="imu",
                        ),
                        orientation=store.types["geometry_msgs/msg/Quaternion"](
                            x=0.0, y=0.0, z=0.0, w=1.0
                        ),
                        orientation_covariance=np.zeros(9),
                        angular_velocity=store.types["geometry_msgs/msg/Vector3"](
                            x=0.0, y=0.0, z=0.0
                        ),
                        angular_velocity_covariance=np.zeros(9),
                        linear_acceleration=store.types["geometry_msgs/msg/Vector3"](
                            x=0.0, y=0.0, z=9.8
                        ),
                        linear_acceleration_covariance=np.zeros(9),
                    )
                else:
                    frame = "world" if topic == "/pose" else "f" * ((i + k) % 7)
                    child = "c" * ((3 * i) % 5)
                    msg = standard_message(store, mt, sec, nsec, rng.normal(size=7), frame, child)
                record = (1_700_000_000 + n - i) * 10**9 + k  # newest stamp recorded first
                writer.write(conns[topic], record, bytes(store.serialize_cdr(msg, mt)))
    return topics


def _db3(bag: Path) -> Path:
    return next(bag.glob("*.db3"))


def _edit(db3: Path, *sql: str) -> None:
    con = sqlite3.connect(db3)
    try:
        for statement in sql:
            con.execute(statement)
        con.commit()
    finally:
        con.close()


def test_mixed_types_and_frame_lengths_equal_rosbags(tmp_path: Path) -> None:
    """Fast path (no fallback allowed) == rosbags, bit for bit, for every pose topic and for
    a selection; the Imu topic is skipped; the topic id packing is in use."""
    bag = tmp_path / "mixed"
    topics = _write_mixed(bag)
    ref = rosbags_reference(bag)
    for path in (bag, _db3(bag)):
        rec = read_bag(path, engine="fast")
        assert "/imu" not in rec.bodies
        assert_same_as_rosbags(rec, ref)
        some = read_bag(path, ["/tf", "/odom"], engine="fast")  # WHERE topic_id IN (...)
        assert_same_as_rosbags(some, {t: ref[t] for t in ("/tf", "/odom")})
    ids = {tid: e.topic for tid, e in rosbag_raw._sqlite_topics(_db3(bag)).items()}
    assert set(ids.values()) == set(topics)
    assert rosbag_raw._packing(_db3(bag), ids) is not None


def test_without_packing_same_result(tmp_path: Path) -> None:
    """No timestamp index, topic ids far apart, or a time span too wide to pack: the query
    returns topic id and time as two columns, and the result is the same."""
    bag = tmp_path / "mixed"
    _write_mixed(bag, n=12)
    ref = rosbags_reference(bag)
    base = read_bag(bag, engine="fast")
    cases = {
        "no_index": ["DROP INDEX timestamp_idx"],
        "big_ids": [
            "UPDATE topics SET id = id * 1000",
            "UPDATE messages SET topic_id = topic_id * 1000",
        ],
        "wide_span": ["UPDATE messages SET timestamp = 0 WHERE id = 2"],  # a zero record time
    }
    for name, sql in cases.items():
        copy = tmp_path / name
        shutil.copytree(bag, copy)
        _edit(_db3(copy), *sql)
        table = rosbag_raw._sqlite_topics(_db3(copy))
        ids = {tid: e.topic for tid, e in table.items()}
        packing = rosbag_raw._packing(_db3(copy), ids)
        assert (packing is None) == (name != "big_ids"), name
        if packing is not None:  # ids up to 5000 take 13 bits, still far from an overflow
            assert packing[1] == 13
        rec = read_bag(copy, engine="fast")
        assert_same_as_rosbags(rec, rosbags_reference(copy))
        for topic in ref:
            np.testing.assert_array_equal(rec[topic].positions, base[topic].positions)


def test_record_order_kept_for_equal_stamps(tmp_path: Path) -> None:
    """Equal header stamps keep the bag's record-time order (as rosbags reads them), though
    the rows are stored the other way round."""
    from rosbags.rosbag2 import Writer

    store = STORES[True]
    bag = tmp_path / "ties"
    with Writer(bag, version=9) as writer:
        a = writer.add_connection("/a", POSE, typestore=store)
        b = writer.add_connection("/b", POSE, typestore=store)
        for i in range(10):  # stored newest record time first, all with one stamp
            pose = np.full(7, float(i))
            for conn in (a, b):
                msg = standard_message(store, POSE, 1_700_000_000, 0, pose, "w", "")
                writer.write(conn, 2_000_000_000 * 10**9 - i, bytes(store.serialize_cdr(msg, POSE)))
    rec = read_bag(bag, engine="fast")
    assert_same_as_rosbags(rec, rosbags_reference(bag))
    np.testing.assert_array_equal(rec["/a"].positions[:, 0], np.arange(9, -1, -1.0))


def test_real_recording_as_ros2_sqlite3(real_dir: Path, tmp_path: Path) -> None:
    """The real Vicon + RealSense bag, converted to ROS 2 sqlite3 by rosbags' own converter:
    fast path == rosbags on TransformStamped and Odometry (Imu topics skipped), and == the
    same bag read as ROS 1."""
    from rosbags.convert import convert
    from rosbags.typesys import Stores, get_typestore

    dst = tmp_path / "real_ros2"
    convert(
        [real_dir / REAL_BAG], dst, "sqlite3", 9, None, "file", None,
        get_typestore(Stores.ROS2_HUMBLE), [], [], [], [],
    )  # fmt: skip
    rec = read_bag(dst, engine="fast")
    assert sorted(rec.bodies) == sorted([VICON, T265])
    assert (len(rec[VICON]), len(rec[T265])) == (57, 228)
    assert_same_as_rosbags(rec, rosbags_reference(dst))
    ros1 = read_bag(real_dir / REAL_BAG, engine="fast")
    for topic in (VICON, T265):
        np.testing.assert_array_equal(rec[topic].times, ros1[topic].times)
        np.testing.assert_array_equal(rec[topic].positions, ros1[topic].positions)
        np.testing.assert_array_equal(rec[topic].orientations, ros1[topic].orientations)
    one = read_bag(_db3(dst), [VICON], engine="fast")[VICON]  # bare file, one topic
    np.testing.assert_array_equal(one.positions, rec[VICON].positions)


# ---------------------------------------------------------------------------------------------
# the decoder's shortcut for messages of one length


def _messages(msgtype: str, cdr: bool, strings: list[tuple[str, str]], big: tuple[int, ...] = ()):
    """Serialized messages with these (frame_id, child_frame_id) strings, packed unaligned into
    one buffer; messages at the ``big`` indexes are big-endian CDR."""
    store = STORES[cdr]
    rng = np.random.default_rng(len(strings))
    blobs, truth = [], []
    for i, (frame, child) in enumerate(strings):
        sec, nsec = int(rng.integers(0, 2**31 - 1)), int(rng.integers(0, 10**9))
        pose = rng.normal(size=7)
        msg = standard_message(store, msgtype, sec, nsec, pose, frame, child)
        if cdr:
            blobs.append(bytes(store.serialize_cdr(msg, msgtype, little_endian=i not in big)))
        else:
            blobs.append(bytes(store.serialize_ros1(msg, msgtype)))
        truth.append((sec, nsec, pose))
    lengths = np.array([len(b) for b in blobs])
    starts = np.concatenate([[5], 5 + np.cumsum(lengths)[:-1]])  # unaligned
    return np.frombuffer(b"12345" + b"".join(blobs), np.uint8), starts, lengths, truth


@pytest.mark.parametrize("cdr", [False, True], ids=["ros1", "cdr"])
@pytest.mark.parametrize("msgtype", [ODOM, TF, POSE, COV])
def test_one_length_different_string_splits(msgtype: str, cdr: bool) -> None:
    """Messages all of one length whose frame_id / child_frame_id lengths differ (so their
    poses sit at different offsets) decode right; so do messages of one layout."""
    layout = POSE_LAYOUTS[msgtype]
    if layout.child:
        split = [("ab", "cdef"), ("abcd", "ef"), ("a", "bcdef"), ("abcdef", "")] * 3
    else:  # CDR pads the frame_id to the pose's 8-byte alignment: 0..3 characters, one length
        split = [("", ""), ("a", ""), ("ab", ""), ("abc", "")] * 3 if cdr else []
    for strings, uniform in ((split, False), ([("world", "Body")] * 12, True)):
        if not strings:
            continue
        buf, starts, lengths, truth = _messages(msgtype, cdr, strings)
        assert (lengths == lengths[0]).all()
        shortcut = _decode_uniform(buf, starts, int(lengths[0]), layout, cdr, 0)
        assert (shortcut is not None) == uniform
        dec = decode_poses(buf, starts, lengths, msgtype, cdr)
        assert dec.ok.all()
        for i, (sec, nsec, pose) in enumerate(truth):
            assert (dec.sec[i], dec.nanosec[i]) == (sec, nsec)
            np.testing.assert_array_equal(dec.poses[i], pose)
        assert not decode_poses(buf, starts, lengths - 8, msgtype, cdr).ok.any()


@pytest.mark.parametrize("msgtype", [ODOM, POSE])
def test_one_length_with_a_refused_message(msgtype: str) -> None:
    """A big-endian message among little-endian ones of the same length is flagged, alone."""
    buf, starts, lengths, truth = _messages(msgtype, True, [("map", "x")] * 9, big=(4,))
    dec = decode_poses(buf, starts, lengths, msgtype, True)
    np.testing.assert_array_equal(np.flatnonzero(~dec.ok), [4])
    for i in (0, 8):
        np.testing.assert_array_equal(dec.poses[i], truth[i][2])


# ---------------------------------------------------------------------------------------------
# damaged files


def _damaged(tmp_path: Path, how: str) -> Path:
    bag = tmp_path / "ok"
    _write_mixed(bag, n=200)
    db3 = tmp_path / f"{how}.db3"
    data = bytearray(_db3(bag).read_bytes())
    page = 4096
    if how == "truncated":
        data = data[: len(data) // 2]
    elif how == "bad_pages":  # b-tree pages in the middle overwritten
        mid = (len(data) // page // 2) * page
        data[mid : mid + 3 * page] = b"\xff" * (3 * page)
    else:  # not a database at all
        data[:100] = b"\x00" * 100
    db3.write_bytes(bytes(data))
    return db3


@pytest.mark.parametrize("how", ["truncated", "bad_pages", "bad_header"])
def test_damaged_db3_names_the_file(tmp_path: Path, how: str) -> None:
    db3 = _damaged(tmp_path, how)
    with pytest.raises(RecordingError) as err:
        read_bag(db3)
    assert err.value.path == str(db3)
    assert "corrupt or truncated ROS bag" in str(err.value)
    assert str(db3) in str(err.value)
    with pytest.raises(RecordingError) as err:
        read_bag(db3, engine="fast")
    assert err.value.path == str(db3)
    assert str(db3) in str(err.value)
    assert "\n" not in str(err.value)
    assert "malformed" in str(err.value) or "not a database" in str(err.value)  # SQLite's why


def test_split_bag_two_storage_files(tmp_path: Path) -> None:
    """A bag split over two .db3 files (as ``ros2 bag record --max-bag-size`` writes it), whose
    files number the topics differently: one track per topic over both files, == rosbags."""
    from rosbags.rosbag2 import Writer
    from ruamel.yaml import YAML

    store = STORES[True]
    types = {"/a": POSE, "/b": ODOM}
    for part in range(2):
        with Writer(tmp_path / f"p{part}", version=9) as writer:
            order = ["/b", "/a"] if part else ["/a", "/b"]  # topic ids 1, 2 swap in file 2
            conns = {t: writer.add_connection(t, types[t], typestore=store) for t in order}
            for i in range(20):
                for t in order:
                    sec = 1_700_000_000 + 100 * part + i
                    pose = np.full(7, 100.0 * part + i)
                    msg = standard_message(store, types[t], sec, 0, pose, "w" * (i % 3), "c")
                    writer.write(conns[t], sec * 10**9, bytes(store.serialize_cdr(msg, types[t])))
    bag = tmp_path / "split"
    bag.mkdir()
    yaml = YAML(typ="safe")
    meta = [yaml.load((tmp_path / f"p{k}" / "metadata.yaml").read_text()) for k in range(2)]
    info = meta[0]["rosbag2_bagfile_information"]
    second = meta[1]["rosbag2_bagfile_information"]
    for k in range(2):
        shutil.copy(tmp_path / f"p{k}" / f"p{k}.db3", bag / f"p{k}.db3")
    info["relative_file_paths"] = ["p0.db3", "p1.db3"]
    info["files"] += second["files"]
    info["message_count"] += second["message_count"]
    info["duration"]["nanoseconds"] = 119 * 10**9
    for item in info["topics_with_message_count"]:
        item["message_count"] *= 2
    with open(bag / "metadata.yaml", "w") as fh:
        yaml.dump(meta[0], fh)
    rec = read_bag(bag, engine="fast")
    assert_same_as_rosbags(rec, rosbags_reference(bag))
    for topic in types:
        expect = np.concatenate([np.arange(20.0), 100 + np.arange(20.0)])
        np.testing.assert_array_equal(rec[topic].positions[:, 0], expect)
