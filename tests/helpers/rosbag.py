"""Helpers shared by the ROS bag tests: the real bag's topics, the rosbags type stores, and the
rosbags library's own reading of a bag to compare mimic's reader against."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from rosbags.highlevel import AnyReader
from rosbags.typesys import Stores, get_typestore

from mimic.recording.rosbag import SUPPORTED_TYPES

REAL_BAG = "ros1_vicon_transformstamped_t265_odometry_1s.bag"


VICON = "/vicon/t265_tracker/t265_tracker"


T265 = "/camera/odom/sample"


STORES = {False: get_typestore(Stores.ROS1_NOETIC), True: get_typestore(Stores.ROS2_HUMBLE)}


def rosbags_reference(path: Path) -> dict[str, dict[str, np.ndarray]]:
    """Every message of every pose topic through rosbags' AnyReader and deserializer."""
    default = None if path.suffix == ".bag" else STORES[True]
    out: dict[str, dict[str, list]] = {}
    with AnyReader([path], default_typestore=default) as reader:
        for conn, rec_t, raw in reader.messages():
            if conn.msgtype not in SUPPORTED_TYPES:
                continue
            msg = reader.deserialize(raw, conn.msgtype)
            if conn.msgtype.endswith("TransformStamped"):
                pos, rot = msg.transform.translation, msg.transform.rotation
            elif conn.msgtype.endswith("/PoseStamped"):
                pos, rot = msg.pose.position, msg.pose.orientation
            else:
                pos, rot = msg.pose.pose.position, msg.pose.pose.orientation
            d = out.setdefault(conn.topic, {"ns": [], "pose": [], "record": [], "frame": []})
            d["ns"].append(msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec)
            d["pose"].append([pos.x, pos.y, pos.z, rot.x, rot.y, rot.z, rot.w])
            d["record"].append(rec_t)
            d["frame"].append(msg.header.frame_id)
    return {t: {k: np.array(v) for k, v in d.items()} for t, d in out.items()}


def assert_same_as_rosbags(rec, ref: dict) -> None:
    """Bulk-decoded tracks equal rosbags' messages (sorted by stamp, stable), bit for bit."""
    assert sorted(rec.bodies) == sorted(ref)
    for topic, d in ref.items():
        tr = rec[topic]
        order = np.argsort(d["ns"], kind="stable")
        sec, nsec = np.divmod(d["ns"][order], 10**9)
        np.testing.assert_array_equal(tr.times, sec + nsec * 1e-9)
        np.testing.assert_array_equal(tr.positions, d["pose"][order, :3])
        np.testing.assert_array_equal(tr.orientations, d["pose"][order, 3:])


def standard_message(store, msgtype: str, sec: int, nsec: int, pose, frame: str, child: str):
    T = store.types
    hdr = {"stamp": T["builtin_interfaces/msg/Time"](sec=sec, nanosec=nsec), "frame_id": frame}
    if "seq" in T["std_msgs/msg/Header"].__dataclass_fields__:
        hdr["seq"] = 7
    header = T["std_msgs/msg/Header"](**hdr)
    point = T["geometry_msgs/msg/Point"](x=pose[0], y=pose[1], z=pose[2])
    quat = T["geometry_msgs/msg/Quaternion"](x=pose[3], y=pose[4], z=pose[5], w=pose[6])
    p = T["geometry_msgs/msg/Pose"](position=point, orientation=quat)
    cov = np.arange(36, dtype=np.float64)
    if msgtype.endswith("TransformStamped"):
        vec = T["geometry_msgs/msg/Vector3"](x=pose[0], y=pose[1], z=pose[2])
        tf = T["geometry_msgs/msg/Transform"](translation=vec, rotation=quat)
        return T[msgtype](header=header, child_frame_id=child, transform=tf)
    if msgtype.endswith("/PoseStamped"):
        return T[msgtype](header=header, pose=p)
    pwc = T["geometry_msgs/msg/PoseWithCovariance"](pose=p, covariance=cov)
    if msgtype.endswith("PoseWithCovarianceStamped"):
        return T[msgtype](header=header, pose=pwc)
    v = T["geometry_msgs/msg/Vector3"](x=1.5, y=-2.0, z=3.0)
    tw = T["geometry_msgs/msg/TwistWithCovariance"](
        twist=T["geometry_msgs/msg/Twist"](linear=v, angular=v), covariance=cov
    )
    return T[msgtype](header=header, child_frame_id=child, pose=pwc, twist=tw)
