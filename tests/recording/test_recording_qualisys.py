"""Qualisys TSV exports: the two real 3D exports in ../shared/real-recordings (values from
SOURCES.md there and from the files' own header and rows), 6D exports written here in QTM's
documented layout, format dispatch, ``mimic inspect`` and the errors of bad files."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation
from typer.testing import CliRunner

from mimic.cli import app
from mimic.errors import RecordingError
from mimic.recording import detect_format, read_recording, summarize_recording
from mimic.recording.qualisys_tsv import read_qualisys_tsv, read_qualisys_tsv_data

SIX = "qualisys_tsv_ball_throws_300hz_6.tsv"
THREE = "qualisys_tsv_ball_throws_300hz_3_tracking_lost.tsv"
BASE = [f"base_{i}" for i in range(1, 7)]


def angle(q1: np.ndarray, q2: np.ndarray) -> np.ndarray:
    """Angle (rad) between rotations given as quaternions (sign-independent)."""
    return (Rotation.from_quat(q1) * Rotation.from_quat(q2).inv()).magnitude()


# --- the real 3D exports ----------------------------------------------------------------------


def test_real_six_throws(real_dir: Path) -> None:
    rec = read_recording(real_dir / SIX)
    assert rec.format == "qualisys-tsv"
    # NO_OF_MARKERS 11: six labelled base markers, five unlabelled slots named by their slot
    assert rec.names() == BASE + [f"unlabelled_{i}" for i in range(7, 12)]
    for tr in rec.bodies.values():
        assert len(tr) == 6282 and tr.msgtype == "qualisys/marker"
    t = rec["base_1"].times
    assert t[0] == 0.0 and t[-1] == pytest.approx(6281 / 300, abs=1e-12)
    assert np.allclose(np.diff(t), 1 / 300, rtol=0, atol=1e-12)  # 300 Hz, the exact frame grid
    # mm -> m: the first row is "1  0.00000  458.418  -659.049  26.654 ..."
    assert np.allclose(rec["base_1"].positions[0], [0.458418, -0.659049, 0.026654], atol=1e-12)
    # 0.000 (all three) where a marker is missing -> NaN; base_3 is hidden in 219 frames
    assert np.isnan(rec["base_3"].positions).all(axis=1).sum() == 219
    assert (~rec["base_1"].valid).sum() == 0
    assert np.isnan(rec["unlabelled_7"].positions[0]).all()
    # markers have no orientation: identity where seen, NaN where not
    for tr in rec.bodies.values():
        seen = np.isfinite(tr.positions).all(axis=1)
        assert np.array_equal(tr.valid, seen)
        assert np.array_equal(tr.orientations[seen], np.tile([0.0, 0.0, 0.0, 1.0], (seen.sum(), 1)))
        assert np.isnan(tr.orientations[~seen]).all()
    # the base is static (under 2 mm of jitter); the thrown ball is an unlabelled trajectory that
    # rises from the base's height (z ~ 3 cm) to above 2 m
    for name in BASE:
        assert np.nanstd(rec[name].positions, axis=0).max() < 2e-3
    moving = [
        n for n in rec.names()
        if n.startswith("unlabelled_") and np.nanmax(rec[n].positions[:, 2]) > 1.0
    ]  # fmt: skip
    assert moving and np.nanmax(rec["unlabelled_7"].positions[:, 2]) == pytest.approx(2.215095)
    # the ball is seen for 4 clean throws of 0.85-1.16 s: hundreds of samples per slot
    assert all(rec[n].valid.sum() > 250 for n in moving)


def test_real_three_throws_tracking_lost(real_dir: Path) -> None:
    data = read_qualisys_tsv_data(real_dir / THREE)
    # this export's header says NO_OF_MARKERS 12 (six labelled, six unlabelled slots)
    assert data.kind == "3D" and data.rate == 300.0 and data.first_frame == 1
    assert data.labels == BASE + [f"unlabelled_{i}" for i in range(7, 13)]
    assert data.unlabelled == [f"unlabelled_{i}" for i in range(7, 13)]
    assert data.positions.shape == (3649, 12, 3)
    assert data.times[-1] == pytest.approx(12.16, abs=1e-12)
    assert data.header["TRAJECTORY_TYPES"][:2] == ["Measured", "Measured"]
    hidden = np.isnan(data.positions).all(axis=2).sum(axis=0)
    assert hidden[:6].tolist() == [0] * 6  # the base is always seen
    assert hidden[6:].min() > 2900  # each unlabelled slot: one short, late-caught descent
    rec = read_recording(real_dir / THREE, bodies=["unlabelled_12", "base_1"])
    assert rec.names() == ["unlabelled_12", "base_1"]
    z = rec["unlabelled_12"].positions[:, 2]
    assert np.nanmax(z) == pytest.approx(2.05651) and np.nanmin(z) < 0.2


def test_real_inspect_json(real_dir: Path) -> None:
    res = CliRunner().invoke(app, ["inspect", "--json", str(real_dir / SIX), str(real_dir / THREE)])
    assert res.exit_code == 0, res.output
    six, three = json.loads(res.stdout)
    assert six["format"] == three["format"] == "qualisys-tsv"
    assert six["header"]["NO_OF_MARKERS"] == "11" and six["header"]["FREQUENCY"] == "300"
    assert six["markers"]["count"] == 11 and six["markers"]["frames"] == 6282
    assert six["markers"]["unlabelled"] == [f"unlabelled_{i}" for i in range(7, 12)]
    assert [b["name"] for b in six["bodies"]][:6] == BASE
    assert six["bodies"][2]["nan"] == 219
    assert six["bodies"][0]["rate_hz"] == pytest.approx(300.0)
    assert six["clock"]["kind"].startswith("exposure")
    assert len(three["bodies"]) == 12
    res = CliRunner().invoke(app, ["inspect", str(real_dir / SIX)], env={"COLUMNS": "150"})
    assert res.exit_code == 0 and "unlabelled_7" in res.output and "markers: 11" in res.output


# --- 3D exports written here -----------------------------------------------------------------


def write_tsv_3d(
    path: Path,
    names: list[str],
    points_m: np.ndarray,
    rate: float,
    *,
    columns: bool = True,
    frame_time: bool = True,
    first_frame: int = 1,
) -> None:
    """points_m[frame, marker, xyz] (NaN = not seen) written as a QTM 3D TSV export (mm, 0.000
    where missing, trailing tab on the name and column rows, as QTM writes them)."""
    n, k, _ = points_m.shape
    mm = np.where(np.isfinite(points_m), points_m * 1000.0, 0.0)
    lines = [
        f"NO_OF_FRAMES\t{n}",
        "NO_OF_CAMERAS\t4",
        f"NO_OF_MARKERS\t{k}",
        f"FREQUENCY\t{rate:g}",
        "NO_OF_ANALOG\t0",
        "DESCRIPTION\t--",
        "TIME_STAMP\t2024-12-11, 15:41:33.098\t68320.78217323",
        "DATA_INCLUDED\t3D",
        "EVENT\tstart\t1\t0.000",
        "MARKER_NAMES\t" + "\t".join(names) + "\t",
        "TRAJECTORY_TYPES\t" + "\t".join(["Measured"] * k),
    ]
    if columns:
        lead = ["Frame", "Time"] if frame_time else []
        cols = [f"{nm} {ax}" for nm in names for ax in "XYZ"]
        lines.append("\t".join(lead + cols) + "\t")
    for i in range(n):
        cells = [f"{v:.3f}" for v in mm[i].reshape(-1)]
        if frame_time:
            cells = [str(first_frame + i), f"{(first_frame - 1 + i) / rate:.5f}"] + cells
        lines.append("\t".join(cells))
    path.write_text("\r\n".join(lines) + "\r\n")


def test_3d_subject_markers_are_a_rigid_body(tmp_path: Path) -> None:
    layout = np.array([[0.05, 0.0, 0.0], [-0.02, 0.04, 0.0], [-0.02, -0.03, 0.015]])
    n, rate = 120, 200.0
    t = np.arange(n) / rate
    rot = Rotation.from_rotvec(np.outer(np.linspace(0, 1.2, n), [0.3, -0.5, 0.8]))
    centre = np.stack([0.4 + t, -0.2 * t, 1.0 + 0.5 * t], axis=1)
    body = np.einsum("nij,kj->nki", rot.as_matrix(), layout) + centre[:, None]
    ball = np.full((n, 1, 3), np.nan)
    ball[30:60, 0] = [1.0, 2.0, 3.0]
    pts = np.concatenate([body, ball], axis=1)
    pts[50, 1] = np.nan  # one of the three body markers hidden: two are not a pose
    names = ["tool:a", "tool:b", "tool:c", ""]
    write_tsv_3d(tmp_path / "s.tsv", names, pts, rate)
    rec = read_recording(tmp_path / "s.tsv")
    assert rec.names() == ["tool:a", "tool:b", "tool:c", "unlabelled_4", "tool"]
    tool = rec["tool"]
    assert tool.msgtype == "qualisys/markers"
    assert np.allclose(tool.times, t, atol=1e-12)
    ok = tool.valid
    assert ok.sum() == n - 1 and not ok[50]  # two visible markers are not a pose
    # centroid of the layout is (0.01/3, 0.01/3, 0.005): the fitted position is the centroid
    want = centre + rot.apply(layout.mean(axis=0))
    assert np.abs(tool.positions[ok] - want[ok]).max() < 2e-6  # 0.001 mm print precision
    rel = rot * rot[0].inv()  # orientation is relative to the first fully visible frame
    assert angle(tool.orientations[ok], rel.as_quat()[ok]).max() < 1e-4
    ball_track = rec["unlabelled_4"]
    assert ball_track.valid.sum() == 30
    assert np.allclose(ball_track.positions[30], [1.0, 2.0, 3.0])
    # explicit marker sets: only they are returned
    only = read_recording(tmp_path / "s.tsv", bodies={"stick": ["tool:a", "tool:b", "tool:c"]})
    assert only.names() == ["stick"]
    assert np.allclose(only["stick"].positions[ok], tool.positions[ok])
    with pytest.raises(RecordingError, match="no marker 'tool:z'"):
        read_recording(tmp_path / "s.tsv", bodies={"stick": ["tool:a", "tool:b", "tool:z"]})
    with pytest.raises(RecordingError, match="needs at least 3 markers"):
        read_recording(tmp_path / "s.tsv", bodies={"stick": ["tool:a", "tool:b"]})


@pytest.mark.parametrize("columns,frame_time", [(True, True), (False, True), (False, False)])
def test_3d_layouts_and_times(tmp_path: Path, columns: bool, frame_time: bool) -> None:
    rng = np.random.default_rng(3)
    pts = rng.uniform(-1.0, 1.0, (50, 2, 3))
    pts[7, 1] = np.nan
    path = tmp_path / "m.tsv"
    write_tsv_3d(
        path, ["a", "a"], pts, 300.0, columns=columns, frame_time=frame_time, first_frame=5
    )
    data = read_qualisys_tsv_data(path)
    assert data.labels == ["a", "a_2"]  # a repeated label gets a suffix, never a silent merge
    assert np.abs(data.positions[~np.isnan(data.positions)] - pts[~np.isnan(pts)]).max() <= 5e-7
    assert np.isnan(data.positions[7, 1]).all() and np.isfinite(data.positions[7, 0]).all()
    # with a Time column that matches (Frame - 1) / FREQUENCY to its 5 decimals: exact frame times;
    # without one: (Frame - 1) / FREQUENCY, or i / FREQUENCY without a Frame column either
    start = 4 / 300 if frame_time else 0.0
    assert np.allclose(data.times, start + np.arange(50) / 300, rtol=0, atol=1e-15)


def test_time_column_is_kept_when_it_is_not_the_frame_grid(tmp_path: Path) -> None:
    path = tmp_path / "ext.tsv"
    write_tsv_3d(path, ["a"], np.ones((4, 1, 3)), 100.0)
    text = (
        path.read_text()
        .replace("\t0.01000\t", "\t0.01500\t")
        .replace("FREQUENCY\t100", "FREQUENCY\tEXT")
    )
    path.write_text(text)
    data = read_qualisys_tsv_data(path)
    assert data.rate == 0.0
    assert data.times.tolist() == [0.0, 0.015, 0.02, 0.03]


def test_detection_by_content_and_suffix(tmp_path: Path) -> None:
    pts = np.ones((3, 1, 3))
    write_tsv_3d(tmp_path / "export.txt", ["m"], pts, 100.0)
    assert detect_format(tmp_path / "export.txt") == "qualisys-tsv"  # the content says so
    assert read_recording(tmp_path / "export.txt").names() == ["m"]
    (tmp_path / "numbers.tsv").write_text("1\t2\t3\n4\t5\t6\n")
    assert detect_format(tmp_path / "numbers.tsv") == "qualisys-tsv"  # the suffix says so
    with pytest.raises(RecordingError, match=r"numbers\.tsv: not a Qualisys TSV export: no header"):
        read_recording(tmp_path / "numbers.tsv")


# --- 6D exports written here ------------------------------------------------------------------


def write_tsv_6d(
    path: Path,
    names: list[str],
    times: np.ndarray,
    pos_m: np.ndarray,
    quats: np.ndarray,
    *,
    lost: str = "nan",
    rot: bool = True,
    euler: bool = True,
) -> None:
    """A QTM 6D TSV export (``_6d.tsv``) as QTM's manual and its exports lay it out: header lines,
    then ``Frame Time <Body> X Y Z Roll Pitch Yaw Residual Rot[0]..Rot[8]`` per body (only the X
    column carries the body's name), mm and degrees, Rot column by column. ``pos_m[frame, body]``
    and ``quats[frame, body]`` (x y z w); a NaN sample is written as NaN cells (``lost="nan"``)
    or as zeros (``lost="zero"``)."""
    n, k, _ = pos_m.shape
    lines = [
        "FILE_VERSION\t2.0.0",
        f"NO_OF_FRAMES\t{n}",
        "NO_OF_CAMERAS\t8",
        f"NO_OF_BODIES\t{k}",
        "FREQUENCY\t100",
        "NO_OF_ANALOG\t0",
        "ANALOG_FREQUENCY\t0",
        "DESCRIPTION\t--",
        "TIME_STAMP\t2020-01-22, 17:47:17\t22107.99179716",
        "DATA_INCLUDED\t6D",
        "BODY_NAMES\t" + "\t".join(names),
    ]
    cols = ["Frame", "Time"]
    for name in names:
        block = ["X", "Y", "Z"]
        block += ["Roll", "Pitch", "Yaw"] if euler else []
        block += ["Residual"]
        block += [f"Rot[{i}]" for i in range(9)] if rot else []
        cols += [f"{name} X"] + block[1:]
    lines.append("\t".join(cols) + "\t")
    for i in range(n):
        cells = [str(i + 1), f"{times[i]:.5f}"]
        for b in range(k):
            p, q = pos_m[i, b], quats[i, b]
            width = 4 + 3 * euler + 9 * rot
            if not (np.isfinite(p).all() and np.isfinite(q).all()):
                cells += ["NaN" if lost == "nan" else "0.000"] * width
                continue
            r = Rotation.from_quat(q)
            cells += [f"{v:.6f}" for v in p * 1000.0]
            if euler:
                cells += [f"{v:.8f}" for v in r.as_euler("XYZ", degrees=True)]
            cells.append("1.23456")
            if rot:
                cells += [f"{v:.10f}" for v in r.as_matrix().T.reshape(-1)]  # column by column
        lines.append("\t".join(cells))
    path.write_text("\n".join(lines) + "\n")


def _bodies(n: int = 80) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    t = np.arange(n) / 100.0
    rot_a = Rotation.from_rotvec(np.outer(np.linspace(0, 2.5, n), [0.0, 0.6, 0.8]))
    rot_b = Rotation.from_euler("zyx", np.stack([np.linspace(-3, 3, n), 0.3 * np.sin(t), t], 1))
    pos = np.stack([np.stack([t, -t, 0.5 + t * t], 1), np.stack([1 - t, 0.2 * t, 2 + 0 * t], 1)], 1)
    quat = np.stack([rot_a.as_quat(), rot_b.as_quat()], 1)
    pos[10:14, 0] = np.nan  # tool not tracked for four frames
    pos[n // 2, 1] = np.nan
    return t, pos, quat


@pytest.mark.parametrize("lost", ["nan", "zero"])
def test_6d_round_trip(tmp_path: Path, lost: str) -> None:
    t, pos, quat = _bodies()
    path = tmp_path / "take_6d.tsv"
    write_tsv_6d(path, ["tool", "bottle"], t, pos, quat, lost=lost)
    assert detect_format(path) == "qualisys-tsv"
    rec = read_recording(path)
    assert rec.format == "qualisys-tsv" and rec.names() == ["tool", "bottle"]
    for b, name in enumerate(["tool", "bottle"]):
        tr = rec[name]
        assert tr.msgtype == "qualisys/6dof"
        assert np.allclose(tr.times, t, atol=1e-12)
        ok = np.isfinite(pos[:, b]).all(axis=1)
        assert np.array_equal(tr.valid, ok)  # lost samples (NaN cells or zero rows) are NaN rows
        assert np.isnan(tr.positions[~ok]).all() and np.isnan(tr.orientations[~ok]).all()
        assert np.abs(tr.positions[ok] - pos[ok, b]).max() <= 5e-10  # mm with 6 decimals
        assert angle(tr.orientations[ok], quat[ok, b]).max() < 1e-8
        # one hemisphere along the track
        q = tr.orientations[ok]
        assert (np.einsum("ij,ij->i", q[1:], q[:-1]) > 0).all()
    with pytest.raises(RecordingError, match="no body or topic 'net'"):
        read_recording(path, bodies=["net"])
    with pytest.raises(RecordingError, match="apply to 3D marker exports"):
        read_recording(path, bodies={"x": ["a", "b", "c"]})


def test_6d_rotation_matrix_is_read_column_by_column(tmp_path: Path) -> None:
    # 90 degrees about z: R = [[0, -1, 0], [1, 0, 0], [0, 0, 1]]; column by column Rot[0..8] is
    # 0 1 0 -1 0 0 0 0 1 (Roll 0, Pitch 0, Yaw 90, as QTM prints them)
    head = (
        "NO_OF_FRAMES\t1\nNO_OF_BODIES\t1\nFREQUENCY\t100\nDATA_INCLUDED\t6D\nBODY_NAMES\tb\n"
        "Frame\tTime\tb X\tY\tZ\tRoll\tPitch\tYaw\tResidual\t"
        + "\t".join(f"Rot[{i}]" for i in range(9))
        + "\n"
    )
    row = "1\t0.00000\t100.0\t200.0\t300.0\t0.0\t0.0\t90.0\t0.5\t0\t1\t0\t-1\t0\t0\t0\t0\t1\n"
    (tmp_path / "z90_6d.tsv").write_text(head + row)
    tr = read_recording(tmp_path / "z90_6d.tsv")["b"]
    assert np.allclose(tr.positions[0], [0.1, 0.2, 0.3])
    assert np.allclose(tr.orientations[0], [0.0, 0.0, np.sqrt(0.5), np.sqrt(0.5)])


def test_6d_euler_only(tmp_path: Path) -> None:
    t, pos, quat = _bodies(30)
    write_tsv_6d(tmp_path / "e_6d.tsv", ["tool", "bottle"], t, pos, quat, rot=False)
    rec = read_qualisys_tsv(tmp_path / "e_6d.tsv")
    for b, name in enumerate(rec.names()):
        ok = np.isfinite(pos[:, b]).all(axis=1)
        assert angle(rec[name].orientations[ok], quat[ok, b]).max() < 1e-6
    write_tsv_6d(tmp_path / "none_6d.tsv", ["tool"], t, pos[:, :1], quat[:, :1], rot=False,
                 euler=False)  # fmt: skip
    with pytest.raises(RecordingError, match="neither Rot"):
        read_recording(tmp_path / "none_6d.tsv")


# --- bad files ---------------------------------------------------------------------------------


def _cut(src: Path, dst: Path, fraction: float) -> Path:
    data = src.read_bytes()
    dst.write_bytes(data[: int(len(data) * fraction)])
    return dst


def test_bad_files(tmp_path: Path, real_dir: Path) -> None:
    # cut mid-row: the last row is short
    cut = _cut(real_dir / SIX, tmp_path / "cut.tsv", 0.5)
    with pytest.raises(RecordingError, match=r"cut\.tsv: wrong column count: line \d+ has \d+ "
                       r"cells, expected 35 \(the last row: a truncated file\?\)"):  # fmt: skip
        read_recording(cut)
    # cut at a row boundary: fewer rows than NO_OF_FRAMES
    text = (real_dir / SIX).read_text()
    rows = text.splitlines(keepends=True)
    (tmp_path / "short.tsv").write_text("".join(rows[:100]))
    with pytest.raises(RecordingError, match="short.tsv: truncated: the header counts 6282 frames"):
        read_recording(tmp_path / "short.tsv")
    # a row with an extra cell in the middle of the file
    rows2 = list(rows)
    rows2[500] = rows2[500].rstrip("\n") + "\t1.0\t2.0\n"
    (tmp_path / "extra.tsv").write_text("".join(rows2))
    with pytest.raises(RecordingError, match="extra.tsv: wrong column count: line 501 has 37"):
        read_recording(tmp_path / "extra.tsv")
    # a cell that is not a number
    rows3 = list(rows)
    rows3[40] = rows3[40].replace("458.", "abc", 1)
    (tmp_path / "text.tsv").write_text("".join(rows3))
    with pytest.raises(RecordingError, match="text.tsv: a data cell is not a number: line 41"):
        read_recording(tmp_path / "text.tsv")
    # the header without data; no header at all (data only)
    (tmp_path / "head.tsv").write_text("".join(rows[:12]))
    with pytest.raises(RecordingError, match="head.tsv: empty recording: .* no data rows"):
        read_recording(tmp_path / "head.tsv")
    (tmp_path / "bare.tsv").write_text("".join(rows[12:40]))
    with pytest.raises(RecordingError, match="bare.tsv: not a Qualisys TSV export: no header"):
        read_recording(tmp_path / "bare.tsv")
    # NO_OF_MARKERS that does not match the columns
    (tmp_path / "count.tsv").write_text(text.replace("NO_OF_MARKERS\t11", "NO_OF_MARKERS\t12", 1))
    with pytest.raises(RecordingError, match="count.tsv: wrong column count: the column row"):
        read_recording(tmp_path / "count.tsv")
    # a header with neither markers nor bodies; an empty Time cell
    (tmp_path / "what.tsv").write_text("NO_OF_FRAMES\t1\nFREQUENCY\t100\n1\t0.0\n")
    with pytest.raises(RecordingError, match="what.tsv: Qualisys TSV header names neither"):
        read_recording(tmp_path / "what.tsv")
    rows4 = list(rows)
    rows4[20] = rows4[20].replace("\t0.02667\t", "\t\t", 1)
    (tmp_path / "notime.tsv").write_text("".join(rows4))
    with pytest.raises(RecordingError, match="notime.tsv: line 21: the Time cell is empty"):
        read_recording(tmp_path / "notime.tsv")


def test_cli_bad_tsv_is_one_line_and_the_rest_is_read(tmp_path: Path, real_dir: Path) -> None:
    cut = _cut(real_dir / THREE, tmp_path / "cut.tsv", 0.3)
    res = CliRunner().invoke(app, ["inspect", str(cut), str(real_dir / SIX)])
    assert res.exit_code == 1
    assert "Traceback" not in res.output
    errors = [ln for ln in res.output.splitlines() if ln.startswith("error:")]
    assert len(errors) == 1 and "cut.tsv" in errors[0] and "wrong column count" in errors[0]
    assert "unlabelled_11" in res.output  # the good file after the bad one is still inspected
    summary = summarize_recording(real_dir / SIX, bodies=["base_2"])
    assert [b["name"] for b in summary["bodies"]] == ["base_2"]
