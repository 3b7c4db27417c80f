"""The paper authors' CSV layout (a time column, ``<Body>.position.x|y|z`` and
``<Body>.orientation.x|y|z|w`` columns): files written from a simulated session, one per session
and one per demonstration, and hand-written ones, read back through ``read_recording`` and
``mimic inspect``; layout detection next to Motive CSV; the errors of bad files."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from mimic.cli import app
from mimic.errors import RecordingError
from mimic.recording import BodyTrack, detect_format, read_recording
from mimic.recording.paper_csv import paper_csv_layout, write_paper_csv

BODIES = ["TrashPickup", "Bottle", "CatchNet"]


@pytest.fixture(scope="module")
def session(tmp_path_factory: pytest.TempPathFactory) -> tuple[dict, dict[str, BodyTrack]]:
    """A 2-demonstration simulated session on the camera's frame grid (Motive CSV, read back)."""
    from mimic.mocap_sim import simulate_to_file

    path = tmp_path_factory.mktemp("paper") / "session.csv"
    truth = simulate_to_file(path, 2, seed=4, fmt="motive-csv")
    return truth, read_recording(path).bodies


def _same(a: BodyTrack, b: BodyTrack) -> None:
    assert np.array_equal(a.times, b.times)
    assert np.array_equal(a.valid, b.valid)
    ok = a.valid
    assert np.array_equal(a.positions[ok], b.positions[ok])  # %.17g: the same doubles
    assert np.array_equal(a.orientations[ok], b.orientations[ok])
    assert np.isnan(b.positions[~ok]).all() and np.isnan(b.orientations[~ok]).all()


def test_one_file_per_session(tmp_path: Path, session) -> None:
    truth, tracks = session
    path = tmp_path / "session_paper.csv"
    write_paper_csv(path, [tracks[n] for n in BODIES])
    assert (
        path.read_text()
        .splitlines()[0]
        .startswith(
            "time,TrashPickup.position.x,TrashPickup.position.y,TrashPickup.position.z,"
            "TrashPickup.orientation.x,TrashPickup.orientation.y,TrashPickup.orientation.z,"
            "TrashPickup.orientation.w,Bottle.position.x"
        )
    )
    assert detect_format(path) == "paper-csv"
    rec = read_recording(path)
    assert rec.format == "paper-csv" and rec.names() == BODIES
    for name in BODIES:
        assert rec[name].msgtype == "paper-csv/pose"
        _same(tracks[name], rec[name])
    assert (~rec["Bottle"].valid).sum() == (~tracks["Bottle"].valid).sum() > 0  # lost frames
    only = read_recording(path, bodies=["Bottle"])
    assert only.names() == ["Bottle"]
    with pytest.raises(RecordingError, match="no body 'Tool' \\(available: TrashPickup, Bottle"):
        read_recording(path, bodies=["Tool"])


@pytest.mark.parametrize("time_column", ["time", "Time", "t", "timestamp"])
def test_one_file_per_demonstration(tmp_path: Path, session, time_column: str) -> None:
    truth, tracks = session
    paths = []
    for demo in truth["demos"]:
        # the paper's windows: 1.5 s from a little before the motion start (no rest at a datum)
        start = demo["motion_start"] - 0.2
        t = tracks["Bottle"].times
        keep = (t >= start) & (t < start + 1.5)
        cut = [
            BodyTrack(n, t[keep], tracks[n].positions[keep], tracks[n].orientations[keep])
            for n in BODIES
        ]
        path = tmp_path / f"demo_{demo['index']:03d}.csv"
        write_paper_csv(path, cut, time_column=time_column)
        paths.append((path, cut))
    for path, cut in paths:
        rec = read_recording(path)
        assert rec.names() == BODIES
        for want in cut:
            _same(want, rec[want.name])
        assert rec["Bottle"].duration == pytest.approx(1.5, abs=0.02)
    res = CliRunner().invoke(app, ["inspect", "--json", *(str(p) for p, _ in paths)])
    assert res.exit_code == 0, res.output
    summaries = json.loads(res.stdout)
    assert [s["format"] for s in summaries] == ["paper-csv"] * len(paths)
    assert [b["name"] for b in summaries[0]["bodies"]] == BODIES
    assert summaries[0]["header"]["time column"] == time_column
    assert summaries[0]["bodies"][1]["rate_hz"] == pytest.approx(truth["camera_rate_hz"], rel=0.02)
    res = CliRunner().invoke(app, ["inspect", str(paths[0][0])], env={"COLUMNS": "150"})
    assert res.exit_code == 0 and "paper-csv/pose" in res.output and "Bottle" in res.output


def test_hand_written_file(tmp_path: Path) -> None:
    # written by hand, not by write_paper_csv: a pandas index column, a demonstration column,
    # columns in another order, a position-only body, empty and NaN cells, a .txt suffix
    path = tmp_path / "throws.txt"
    path.write_text(
        ",demo,Ball.position.z,Ball.position.x,Ball.position.y,Timestamp,"
        "Tool.orientation.w,Tool.orientation.x,Tool.orientation.y,Tool.orientation.z,"
        "Tool.position.x,Tool.position.y,Tool.position.z\n"
        "0,1,1.5,0.1,0.2,10.00,1,0,0,0,1,2,3\n"
        "1,1,1.6,0.2,0.3,10.01,0.7071067811865476,0,0,0.7071067811865476,1.5,2,3\n"
        "2,1,,0.3,0.4,10.02,NaN,0,0,0,1,2,3\n"
        "3,2,1.8,0.4,0.5,10.03,1,0,0,0,1,2,3\n"
    )
    assert detect_format(path) == "paper-csv"
    layout = paper_csv_layout(path)
    assert layout.time == "Timestamp" and list(layout.bodies) == ["Ball", "Tool"]
    assert layout.ignored == ["", "demo"]
    rec = read_recording(path)
    ball, tool = rec["Ball"], rec["Tool"]
    assert ball.times.tolist() == [10.0, 10.01, 10.02, 10.03]
    assert ball.positions[1].tolist() == [0.2, 0.3, 1.6]
    assert ball.valid.tolist() == [True, True, False, True]  # an empty cell: a lost sample
    assert ball.orientations[0].tolist() == [0.0, 0.0, 0.0, 1.0]  # position only: identity
    assert np.isnan(ball.orientations[2]).all() and np.isnan(ball.positions[2]).all()
    assert tool.valid.tolist() == [True, True, False, True]  # NaN in the quaternion: lost too
    assert np.allclose(tool.orientations[1], [0, 0, np.sqrt(0.5), np.sqrt(0.5)])
    assert tool.positions[1].tolist() == [1.5, 2.0, 3.0]


def test_does_not_collide_with_motive(tmp_path: Path, real_dir: Path) -> None:
    motive = real_dir / "motive_v1.23_robot_body_with_dropout_120hz.csv"
    assert detect_format(motive) == "motive-csv"
    # a time column alone, or pose columns without a time column, is not the paper's layout
    (tmp_path / "a.csv").write_text("time,x,y,z\n0,1,2,3\n")
    (tmp_path / "b.csv").write_text("stamp,B.position.x,B.position.y,B.position.z\n0,1,2,3\n")
    for name in ("a.csv", "b.csv"):
        with pytest.raises(RecordingError, match="not a Motive export .* paper's layout"):
            detect_format(tmp_path / name)


def test_bad_files(tmp_path: Path) -> None:
    head = "time,B.position.x,B.position.y,B.position.z,B.orientation.x,B.orientation.y,"
    head += "B.orientation.z,B.orientation.w\n"
    row = "{t},1,2,3,0,0,0,1\n"
    cases = {
        "noz.csv": ("time,B.position.x,B.position.y\n0,1,2\n", r"no B\.position\.z column"),
        "halfq.csv": (
            "time,B.position.x,B.position.y,B.position.z,B.orientation.w\n0,1,2,3,1\n",
            r"some orientation columns but not B\.orientation\.x",
        ),
        "short.csv": (
            head + row.format(t=0) + "0.01,1,2",
            r"line 3 has 3 cells, the header 8 "
            r"\(the last row: a truncated file\?\)",
        ),  # fmt: skip
        "long.csv": (
            head + row.format(t=0) + "0.01,1,2,3,0,0,0,1,9\n" + row.format(t=0.02),
            "line 3 has 9 cells",
        ),  # fmt: skip
        "text.csv": (
            head + row.format(t=0) + row.format(t=0.01).replace(",2,", ",two,"),
            r"line 3: column 'B\.position\.y' is not a number \('two'\)",
        ),  # fmt: skip
        "back.csv": (
            head + row.format(t=1) + row.format(t=0.5),
            r"line 3: 'time' goes back from 1\.000000 to 0\.500000 s",
        ),  # fmt: skip
        "notime.csv": (head + row.format(t=0) + row.format(t=""), r"line 3: the 'time' cell"),
        "header.csv": (head, "empty recording: the CSV has a header but no rows"),
    }
    for name, (text, reason) in cases.items():
        (tmp_path / name).write_text(text)
        with pytest.raises(RecordingError, match=f"{name}: .*{reason}"):
            read_recording(tmp_path / name)
    res = CliRunner().invoke(app, ["inspect", str(tmp_path / "short.csv")])
    assert res.exit_code == 1 and "Traceback" not in res.output
    assert res.output.startswith("error:") and "short.csv" in res.output


def test_writer_rejects_bad_input(tmp_path: Path) -> None:
    a = BodyTrack("A", [0.0, 0.1], np.zeros((2, 3)), np.tile([0, 0, 0, 1.0], (2, 1)))
    b = BodyTrack("B", [0.0, 0.2], np.zeros((2, 3)), np.tile([0, 0, 0, 1.0], (2, 1)))
    with pytest.raises(ValueError, match="does not share"):
        write_paper_csv(tmp_path / "x.csv", [a, b])
    with pytest.raises(ValueError, match="time_column"):
        write_paper_csv(tmp_path / "x.csv", [a], time_column="seconds")
    with pytest.raises(ValueError, match="at least one track"):
        write_paper_csv(tmp_path / "x.csv", [])
    assert not (tmp_path / "x.csv").exists()
