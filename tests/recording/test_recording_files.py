"""Motive CSV and C3D readers, format dispatch and ``mimic inspect``, on the real public files in
../shared/real-recordings (values from SOURCES.md there) and on files written here."""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation
from typer.testing import CliRunner

from mimic.cli import app
from mimic.errors import RecordingError
from mimic.recording import BodyTrack, read_recording, summarize_recording
from mimic.recording.c3d import read_c3d, read_c3d_markers
from mimic.recording.motive_csv import read_motive_csv, write_motive_csv

V123 = "motive_v1.23_robot_body_with_dropout_120hz.csv"
V122 = "motive_v1.22_two_bodies_euler_mm_60hz.csv"
VICON = "c3d_vicon_nexus_box_handling_emg_100hz.c3d"
QUALISYS = "c3d_qualisys_fullbody_forceplates_200hz.c3d"
BAG = "ros1_vicon_transformstamped_t265_odometry_1s.bag"


def same_rotation(q1: np.ndarray, q2: np.ndarray) -> np.ndarray:
    """Angle (rad) between rotations given as quaternions (sign-independent)."""
    return (Rotation.from_quat(q1) * Rotation.from_quat(q2).inv()).magnitude()


# --- Motive 1.23 (quaternions, metres, Y up, a dropout at frame 4) ----------------------------


def test_motive_123_real_file(real_dir: Path) -> None:
    rec = read_motive_csv(real_dir / V123)
    assert rec.format == "motive-csv"
    assert rec.names() == ["ernesto_body"]  # markers and rigid-body markers are not bodies
    body = rec["ernesto_body"]
    assert len(body) == 499
    assert body.times[0] == 0.0 and body.times[-1] == pytest.approx(4.15)
    assert np.diff(body.times).mean() == pytest.approx(1 / 120, rel=1e-6)
    # frame 4 is the tracking dropout: NaN, kept in place; every other frame is tracked
    assert np.flatnonzero(~body.valid).tolist() == [4]
    assert np.isnan(body.positions[4]).all() and np.isnan(body.orientations[4]).all()
    assert body.times[4] == pytest.approx(0.033333)
    # first data row: 0,0.000000,-0.008570,-0.649345,-0.001615,-0.760444,3.717927,0.045963,-2.209530
    np.testing.assert_allclose(body.positions[0], [3.717927, 0.045963, -2.209530], atol=1e-9)
    assert same_rotation(body.orientations[0], [-0.008570, -0.649345, -0.001615, -0.760444]) < 1e-5
    assert np.nanmean(body.positions[:, 1]) == pytest.approx(0.046, abs=0.001)  # y up
    np.testing.assert_allclose(np.linalg.norm(body.orientations[body.valid], axis=1), 1.0)
    # one hemisphere along the trajectory
    q = body.orientations[body.valid]
    assert (np.einsum("ij,ij->i", q[1:], q[:-1]) > 0).all()
    # parked robot: under 1 mm of jitter
    assert (np.nanmax(body.positions, 0) - np.nanmin(body.positions, 0)).max() < 0.002


def test_motive_123_z_up(real_dir: Path) -> None:
    yup = read_motive_csv(real_dir / V123)["ernesto_body"]
    zup = read_motive_csv(real_dir / V123, z_up=True)["ernesto_body"]
    # (x, y, z)_Yup -> (x, -z, y): the body's height (0.046 m) becomes z
    np.testing.assert_allclose(zup.positions[0], [3.717927, 2.209530, 0.045963], atol=1e-9)
    assert np.isnan(zup.positions[4]).all() and np.isnan(zup.orientations[4]).all()
    m = np.array([[1, 0, 0], [0, 0, -1], [0, 1, 0]], dtype=float)
    assert np.linalg.det(m) == pytest.approx(1.0)  # a rotation, not a reflection
    ok = yup.valid
    r_y = Rotation.from_quat(yup.orientations[ok]).as_matrix()
    r_z = Rotation.from_quat(zup.orientations[ok]).as_matrix()
    np.testing.assert_allclose(r_z, m @ r_y @ m.T, atol=1e-9)
    # a point fixed on the body maps consistently: M (R p + t) == R' (M p) + t'
    p_body = np.array([0.1, -0.2, 0.3])
    world_y = r_y @ p_body + yup.positions[ok]
    world_z = r_z @ (m @ p_body) + zup.positions[ok]
    np.testing.assert_allclose(world_z, world_y @ m.T, atol=1e-9)


# --- Motive 1.22 (no row labels, Euler degrees, no units key: mm) -----------------------------


def _v122_markers(path: Path, prefix: str) -> np.ndarray:
    """Marker positions [frame, marker, xyz] in metres of the Marker columns named prefix:*."""
    rows = list(csv.reader(path.open()))
    types, names = rows[2], rows[3]
    labels = sorted({n for t, n in zip(types, names, strict=False) if t == "Marker" and
                     n.startswith(prefix + ":")})  # fmt: skip
    data = np.array([[float(c) if c else np.nan for c in r[: len(types)]] for r in rows[7:]])
    cols = [[i for i, n in enumerate(names) if n == lbl] for lbl in labels]
    return np.stack([data[:, c] for c in cols], axis=1) / 1000.0


def test_motive_122_real_file(real_dir: Path) -> None:
    rec = read_motive_csv(real_dir / V122)
    assert rec.names() == ["RigidBody 01", "RigidBody 02"]
    for body in rec.bodies.values():
        assert len(body) == 227
        assert body.times[0] == 0.0 and body.times[-1] == pytest.approx(3.766667)
        assert np.diff(body.times).mean() == pytest.approx(1 / 60, rel=1e-5)  # export rate 60 Hz
        assert body.valid.all()
    rb1 = rec["RigidBody 01"]
    # first row: Rotation -5.911591,29.923708,2.317891 (deg),
    # Position -10.650912,155.687256,-27.749178 (mm)
    np.testing.assert_allclose(
        rb1.positions[0], [-0.010650912, 0.155687256, -0.027749178], atol=1e-12
    )
    expected = Rotation.from_euler("XYZ", [-5.911591, 29.923708, 2.317891], degrees=True)
    assert same_rotation(rb1.orientations[0], expected.as_quat()) < 1e-9
    # nearly static: RB01 rotates about 1 degree; its pivot (and its markers) move < 1 mm here
    # (SOURCES.md says "about 3 mm"; the file's Position columns span 0.85 mm); RB02 < 0.5 mm
    drift = np.linalg.norm(rb1.positions - rb1.positions[0], axis=1).max()
    assert 0.0003 < drift < 0.002
    turn = np.degrees(same_rotation(rb1.orientations, rb1.orientations[0])).max()
    assert 0.5 < turn < 2.0
    rb2 = rec["RigidBody 02"]
    assert np.linalg.norm(rb2.positions - rb2.positions[0], axis=1).max() < 0.0005


def test_motive_122_euler_order_fits_the_markers(real_dir: Path) -> None:
    """The file does not state its Euler order; the rigid body's own markers do. With the right
    convention each marker is fixed in the body frame over the take."""
    rb1 = read_motive_csv(real_dir / V122)["RigidBody 01"]
    markers = _v122_markers(real_dir / V122, "RigidBody 01")
    assert markers.shape == (227, 4, 3)
    eul = np.degrees(Rotation.from_quat(rb1.orientations).as_euler("XYZ"))

    def spread(order: str) -> float:
        rot = Rotation.from_euler(order, eul, degrees=True).as_matrix()  # N x 3 x 3
        local = np.einsum("nji,nkj->nki", rot, markers - rb1.positions[:, None, :])
        return float(np.linalg.norm(local - local[0], axis=2).max())

    assert spread("XYZ") < 2e-5  # 0.02 mm: markers stay put in the body frame
    assert spread("xyz") > 2.5 * spread("XYZ")  # extrinsic order would not fit
    assert spread("ZYX") > 5 * spread("XYZ")


# --- C3D ---------------------------------------------------------------------------------------


def test_c3d_vicon_real_file(real_dir: Path) -> None:
    rec = read_c3d(real_dir / VICON)
    assert rec.format == "c3d"
    assert rec.names() == ["boite", "Daphnee"]  # grouped by Subject: prefix
    box = rec["boite"]
    assert len(box) == 580
    assert box.times[0] == 0.0 and box.times[-1] == pytest.approx(5.79)
    assert np.diff(box.times) == pytest.approx(0.01)
    assert box.valid.all()  # box markers have gaps, but never fewer than 3 visible
    span = np.ptp(box.positions, axis=0)
    assert 0.40 < span[0] < 0.50  # ~45 cm in x
    assert 0.29 < span[2] < 0.39  # ~34 cm in z
    # the fitted pose reproduces the 8 box markers (the box is rigid) within a few mm
    markers = read_c3d_markers(real_dir / VICON)
    cols = [markers.index(lbl) for lbl in markers.labels if lbl.startswith("boite:")]
    pts = markers.positions[:, cols]
    assert len(cols) == 8 and not np.isnan(pts).all(axis=2).all(axis=0).any()
    vis = np.isfinite(pts).all(axis=2)
    ref_frame = int(np.flatnonzero(vis.all(axis=1))[0])
    assert same_rotation(box.orientations[ref_frame], [0, 0, 0, 1]) < 1e-9
    ref = pts[ref_frame] - pts[ref_frame].mean(axis=0)
    rot = Rotation.from_quat(box.orientations).as_matrix()
    pred = np.einsum("nij,kj->nki", rot, ref) + box.positions[:, None, :]
    err = np.linalg.norm(pred - pts, axis=2)[vis]
    assert np.median(err) < 0.002 and err.max() < 0.01
    # positions are the centroid where all markers are visible
    full = vis.all(axis=1)
    np.testing.assert_allclose(box.positions[full], pts[full].mean(axis=1), atol=1e-12)


def test_c3d_vicon_markers(real_dir: Path) -> None:
    markers = read_c3d_markers(real_dir / VICON)
    assert len(markers.labels) == 51 and markers.rate == 100.0 and markers.first_frame == 1
    assert all(lbl == lbl.strip() for lbl in markers.labels)
    hidden = np.isnan(markers.positions).any(axis=2).sum(axis=0)
    assert (hidden > 0).sum() == 13
    assert markers.labels[int(np.argmax(hidden))] == "Daphnee:SCAP_CP" and hidden.max() == 92
    assert np.nanmax(np.abs(markers.positions)) < 3.0  # mm converted to metres


def test_c3d_qualisys_real_file(real_dir: Path) -> None:
    markers = read_c3d_markers(real_dir / QUALISYS)
    assert markers.rate == 200.0 and markers.first_frame == 705
    assert markers.positions.shape == (340, 55, 3)
    assert markers.times[0] == pytest.approx(704 / 200) and markers.times[-1] == pytest.approx(
        1043 / 200
    )
    z = markers.positions[..., 2]
    assert 0.005 < z.min() < 0.01 and 1.49 < z.max() < 1.50  # z vertical, 8-1496 mm
    # no Subject: prefixes, so no default rigid body; the error lists the markers
    with pytest.raises(RecordingError, match="no rigid bodies.*L_IAS"):
        read_c3d(real_dir / QUALISYS)
    head = read_c3d(real_dir / QUALISYS, {"head": ["L_HDF", "L_HDB", "R_HDB", "R_HDF"]})["head"]
    assert len(head) == 340 and head.valid.all()
    assert head.times[0] == pytest.approx(3.52)
    assert 1.3 < head.positions[:, 2].mean() < 1.6  # head height
    with pytest.raises(RecordingError, match="no marker 'NOSE'"):
        read_c3d(real_dir / QUALISYS, {"head": ["L_HDF", "L_HDB", "NOSE"]})


def _write_c3d(path: Path, labels: list[str], points_m: np.ndarray, rate: float) -> None:
    """points_m[frame, marker, xyz] metres (NaN = hidden) written as a mm C3D through ezc3d."""
    import ezc3d

    c3d = ezc3d.c3d()
    c3d["parameters"]["POINT"]["RATE"]["value"] = [rate]
    c3d["parameters"]["POINT"]["LABELS"]["value"] = tuple(labels)
    c3d["parameters"]["POINT"]["UNITS"]["value"] = ["mm"]
    n, k, _ = points_m.shape
    data = np.ones((4, k, n))
    data[:3] = np.transpose(points_m * 1000.0, (2, 1, 0))
    c3d["data"]["points"] = data
    c3d.write(str(path))


def test_c3d_kabsch_known_rotation(tmp_path: Path) -> None:
    rng = np.random.default_rng(3)
    shape = np.array([[0.10, 0.0, 0.0], [-0.05, 0.08, 0.0], [-0.05, -0.08, 0.02], [0.0, 0.0, 0.12]])
    n = 60
    t = np.arange(n) / 100.0
    rotvecs = np.stack([2.0 * t, np.sin(3 * t), 0.5 - t], axis=1)  # up to ~70 degrees
    truth = Rotation.from_rotvec(rotvecs)
    centre = np.stack([1.0 + t, 0.3 * t, 1.2 - 0.5 * t**2], axis=1)
    pts = np.einsum("nij,kj->nki", truth.as_matrix(), shape) + centre[:, None, :]
    pts[10, 1] = np.nan  # one marker hidden: still fitted (3 left)
    pts[20, [0, 2]] = np.nan  # two hidden: only 2 left -> NaN
    pts[0, 3] = np.nan  # frame 0 incomplete: the reference is frame 1
    labels = ["tool:a", "tool:b", "tool:c", "tool:d", "other:x"]
    extra = rng.normal(size=(n, 1, 3))  # a lone marker of another subject: not a body
    _write_c3d(tmp_path / "syn.c3d", labels, np.concatenate([pts, extra], axis=1), 100.0)

    rec = read_recording(tmp_path / "syn.c3d")
    assert rec.names() == ["tool"]
    tool = rec["tool"]
    assert len(tool) == n and np.flatnonzero(~tool.valid).tolist() == [20]
    np.testing.assert_allclose(tool.times, t, atol=1e-12)
    expected = truth * truth[1].inv()  # orientation relative to the reference shape (frame 1)
    ok = tool.valid
    ang = same_rotation(tool.orientations[ok], expected[ok].as_quat())
    assert ang.max() < 1e-5  # float32 storage in C3D: ~1e-6 relative
    centroid = centre + truth.apply(np.tile(shape.mean(axis=0), (n, 1)))
    err = np.linalg.norm(tool.positions[ok] - centroid[ok], axis=1)
    assert err.max() < 1e-6  # also at frame 10 (marker b hidden) and frame 0 (d hidden)
    q = tool.orientations[ok]
    assert (np.einsum("ij,ij->i", q[1:], q[:-1]) > 0).all()


# --- write_motive_csv -> read_motive_csv ------------------------------------------------------


def _tracks(n: int = 50) -> list[BodyTrack]:
    t = np.arange(n) / 120.0
    rot = Rotation.from_euler("zyx", np.stack([3 * t, np.sin(5 * t), 0.2 + t], axis=1))
    q = rot.as_quat()
    q[q[:, 3] < 0] *= -1
    pos = np.stack([0.94 - 2 * t, 0.32 + 0.1 * t, 1.0 + 0.5 * np.sin(4 * t)], axis=1)
    pos_b = pos + [0.02, 0.0, -0.05]
    effector = BodyTrack(
        "/mocap_node/TrashPickup/Odom", t, pos, q, topic="/mocap_node/TrashPickup/Odom"
    )
    bottle = BodyTrack("Bottle", t, pos_b.copy(), q[::-1].copy())
    bottle.positions[7] = np.nan  # a lost frame
    bottle.orientations[7] = np.nan
    return [effector, bottle]


@pytest.mark.parametrize("units", ["Meters", "Millimeters", "Centimeters"])
@pytest.mark.parametrize("y_up", [False, True])
def test_motive_round_trip(tmp_path: Path, units: str, y_up: bool) -> None:
    tracks = _tracks()
    out = tmp_path / "take.csv"
    write_motive_csv(out, tracks, frame_rate=120.0, units=units, y_up=y_up)
    assert [p.name for p in tmp_path.iterdir()] == ["take.csv"]  # no temp file left
    rec = read_recording(out, z_up=y_up)
    assert rec.names() == ["TrashPickup", "Bottle"]
    unit_m = {"Meters": 1.0, "Millimeters": 1e-3, "Centimeters": 1e-2}[units]
    for src, name in zip(tracks, ["TrashPickup", "Bottle"], strict=True):
        got = rec[name]
        np.testing.assert_allclose(got.times, src.times, atol=1e-6)
        np.testing.assert_array_equal(got.valid, src.valid)
        np.testing.assert_allclose(got.positions[src.valid], src.positions[src.valid],
                                   atol=max(unit_m, 1e-3) * 1e-6 * 1.01)  # fmt: skip
        assert same_rotation(got.orientations[src.valid], src.orientations[src.valid]).max() < 1e-5
    # the file itself: Motive's header and, for Y up, the height in the Y column
    rows = list(csv.reader(out.open(newline="")))
    meta = dict(zip(rows[0][0::2], rows[0][1::2], strict=False))
    assert meta["Format Version"] == "1.23" and meta["Length Units"] == units
    assert meta["Rotation Type"] == "Quaternion" and meta["Capture Frame Rate"] == "120.000000"
    assert rows[2][:3] == ["", "Type", "Rigid Body"] and rows[6][:2] == ["Frame", "Time (Seconds)"]
    first = [float(v) for v in rows[7][6:9]]  # TrashPickup position X, Y, Z
    height = tracks[0].positions[0, 2] / unit_m
    assert first[1 if y_up else 2] == pytest.approx(height, abs=1e-5)
    lost = rows[7 + 7]
    assert lost[9:16] == [""] * 7  # Bottle's 7 cells empty at the lost frame
    assert out.read_bytes().count(b"\r\n") == len(rows)  # CRLF, like Motive


def test_motive_writer_rejects_bad_input(tmp_path: Path) -> None:
    tracks = _tracks()
    with pytest.raises(ValueError, match="units"):
        write_motive_csv(tmp_path / "x.csv", tracks, 120.0, units="furlongs")
    other = BodyTrack("Late", tracks[0].times + 0.5, tracks[0].positions, tracks[0].orientations)
    with pytest.raises(ValueError, match="share"):
        write_motive_csv(tmp_path / "x.csv", [tracks[0], other], 120.0)
    assert not (tmp_path / "x.csv").exists()


# --- errors ------------------------------------------------------------------------------------


def test_errors(tmp_path: Path, real_dir: Path) -> None:
    plain = tmp_path / "plain.csv"
    plain.write_text("time,x,y,z\n0,1,2,3\n")
    with pytest.raises(RecordingError, match="plain.csv: a CSV that is not a Motive export"):
        read_recording(plain)
    with pytest.raises(RecordingError, match="not a Motive CSV export"):
        read_motive_csv(plain)
    with pytest.raises(RecordingError, match="missing.csv: no such file"):
        read_recording(tmp_path / "missing.csv")
    with pytest.raises(RecordingError, match="no such file"):
        read_c3d(tmp_path / "missing.c3d")
    with pytest.raises(
        RecordingError, match=r"no rigid body 'Tool' \(available: RigidBody 01, RigidBody 02\)"
    ):
        read_recording(real_dir / V122, bodies=["RigidBody 01", "Tool"])
    with pytest.raises(RecordingError, match=r"'arm'.*available: Daphnee, boite"):
        read_recording(real_dir / VICON, bodies=["arm"])
    notes = tmp_path / "notes.txt"
    notes.write_text("hello\n")
    with pytest.raises(RecordingError, match="unknown recording format '.txt'"):
        read_recording(notes)
    empty = tmp_path / "empty.csv"
    empty.write_bytes(b"")
    with pytest.raises(RecordingError, match="empty recording"):
        read_recording(empty)
    header_only = tmp_path / "header_only.csv"
    header_only.write_text("".join((real_dir / V123).read_text().splitlines(True)[:7]))
    with pytest.raises(RecordingError, match="empty recording"):
        read_recording(header_only)
    markers_only = tmp_path / "markers_only.csv"
    markers_only.write_text(
        "Format Version,1.23,Take Name,m,Length Units,Millimeters\n\n"
        ",Type,Marker,Marker,Marker\n,Name,M1,M1,M1\n,ID,1,1,1\n,,Position,Position,Position\n"
        "Frame,Time (Seconds),X,Y,Z\n0,0.0,1,2,3\n"
    )
    with pytest.raises(RecordingError, match="no rigid bodies"):
        read_recording(markers_only)
    broken = tmp_path / "broken.c3d"
    broken.write_bytes((real_dir / VICON).read_bytes()[:3000])
    with pytest.raises(RecordingError, match="broken.c3d: cannot read C3D file"):
        read_recording(broken)
    folder = tmp_path / "folder"
    folder.mkdir()
    with pytest.raises(RecordingError, match="not a ROS 2 bag"):
        read_recording(folder)


def test_selected_bodies(real_dir: Path) -> None:
    rec = read_recording(real_dir / V122, bodies=["RigidBody 02"])
    assert rec.names() == ["RigidBody 02"]
    rec = read_recording(real_dir / VICON, bodies=["boite"])
    assert rec.names() == ["boite"]


# --- inspect -----------------------------------------------------------------------------------


def test_summary(real_dir: Path) -> None:
    s = summarize_recording(real_dir / V123)
    (b,) = s["bodies"]
    assert b["name"] == "ernesto_body" and b["samples"] == 499 and b["nan"] == 1
    assert b["tracked"] == 498
    assert b["rate_hz"] == pytest.approx(120.0, rel=1e-4)
    assert b["duration_s"] == pytest.approx(4.15)
    assert b["largest_gap_s"] == pytest.approx(2 / 120, abs=1e-5)  # frame 3 -> 5 over the dropout
    assert b["largest_gap_at_s"] == pytest.approx(0.025)
    assert s["header"]["Length Units"] == "Meters"
    c = summarize_recording(real_dir / QUALISYS)  # no rigid body, but markers to report
    assert c["bodies"] == [] and c["markers"]["count"] == 55 and c["markers"]["first_frame"] == 705
    v = summarize_recording(real_dir / VICON)
    assert v["markers"]["with_gaps"] == 13 and v["markers"]["most_hidden_frames"] == 92


def test_cli_inspect(real_dir: Path) -> None:
    runner = CliRunner()
    res = runner.invoke(app, ["inspect", str(real_dir / V123)], env={"COLUMNS": "120"})
    assert res.exit_code == 0, res.output
    assert "ernesto_body" in res.output and "499" in res.output and "120.00" in res.output

    res = runner.invoke(app, ["inspect", "--json", str(real_dir / V123), str(real_dir / V122)])
    assert res.exit_code == 0, res.output
    data = json.loads(res.stdout)
    assert [len(d["bodies"]) for d in data] == [1, 2]
    assert data[0]["bodies"][0]["nan"] == 1
    assert data[1]["bodies"][1]["name"] == "RigidBody 02"
    assert math.isclose(data[1]["bodies"][0]["rate_hz"], 60.0, rel_tol=1e-4)


def test_cli_inspect_bad_file_keeps_going(tmp_path: Path, real_dir: Path) -> None:
    bad = tmp_path / "bad.csv"
    bad.write_text("a,b\n1,2\n")
    res = CliRunner().invoke(app, ["inspect", str(bad), str(real_dir / VICON)])
    assert res.exit_code == 1
    assert "Traceback" not in res.output
    errors = [ln for ln in res.output.splitlines() if ln.startswith("error:")]
    assert len(errors) == 1 and "bad.csv" in errors[0] and "not a Motive export" in errors[0]
    assert "boite" in res.output  # the good file after the bad one is still inspected

    res = CliRunner().invoke(app, ["inspect", "--json", str(bad), str(real_dir / VICON)])
    assert res.exit_code == 1
    data = json.loads(res.stdout)
    assert "error" in data[0] and data[1]["bodies"][0]["name"] == "boite"


def test_cli_inspect_bag(real_dir: Path) -> None:
    pytest.importorskip("mimic.recording.rosbag", reason="the ROS bag reader is not written yet")
    res = CliRunner().invoke(app, ["inspect", "--json", str(real_dir / BAG)])
    assert res.exit_code == 0, res.output
    (summary,) = json.loads(res.stdout)
    bodies = {b["topic"]: b for b in summary["bodies"]}
    assert bodies["/vicon/t265_tracker/t265_tracker"]["samples"] == 57
    assert bodies["/camera/odom/sample"]["samples"] == 228
    others = {t["topic"]: t for t in summary["other_topics"]}
    assert others["/camera/gyro/sample"]["count"] == 231
    assert others["/camera/accel/sample"]["msgtype"].endswith("Imu")
