"""`mimic view ... --out FILE.rrd`: the rerun file is read back with rerun's own dataframe reader
and its entity paths and values are checked against the TRAJ.json, the dataset and the recording
they came from (the arm against FK, the bottle's flight against the planner's landing)."""

from __future__ import annotations

import json

import numpy as np
import pytest
from typer.testing import CliRunner

from mimic.cli import app
from mimic.features import IDX, POS, TARGET, release_index

rdf = pytest.importorskip("rerun.dataframe", reason="the rerun extra is not installed")


def _view(source, out):
    res = CliRunner().invoke(app, ["view", str(source), "--out", str(out)])
    assert res.exit_code == 0, res.output
    return rdf.load_recording(str(out))


def _column(rec, entity, component, static=False):
    """(times in s, values) of one entity's component; static: values only."""
    view = rec.view(index="time", contents=entity)
    table = (view.select_static() if static else view.select()).read_all()
    values = [row for row in table.column(f"{entity}:{component}").to_pylist() if row is not None]
    if static:
        return None, values
    return table.column("time").cast("int64").to_numpy() * 1e-9, values


def _entities(rec):
    return {c.entity_path for c in rec.schema().component_columns()}


@pytest.fixture(scope="module")
def traj(tmp_path_factory):
    from mimic.plan import write_plan_csv
    from mimic.robot.reference import reference_throw

    d = tmp_path_factory.mktemp("rerun-traj")
    write_plan_csv(reference_throw(), d / "plan.csv")
    res = CliRunner().invoke(app, ["plan", str(d / "plan.csv"), "--out", str(d / "traj.json")])
    assert res.exit_code == 0, res.output
    return d / "traj.json", _view(d / "traj.json", d / "traj.rrd")


def test_traj_arm_follows_fk(traj):
    from mimic.export.rrd import arm_chain

    path, rec = traj
    data = json.loads(path.read_text())
    expected = {"/robot/arm", "/robot/tool", "/robot/tool/trail", "/robot/events"}
    expected |= {"/robot/release", "/target", "/bottle", "/bottle/trail"}
    assert expected <= _entities(rec)
    times, strips = _column(rec, "/robot/arm", "LineStrip3D")
    assert times[0] == 0.0 and times[-1] == pytest.approx(data["duration"], abs=1e-6)
    q0 = np.array([data["points"][0]["positions"], data["points"][-1]["positions"]])
    want = arm_chain(q0, data["robot_config"])
    np.testing.assert_allclose(np.array(strips[0][0]), want[0], atol=1e-6)
    np.testing.assert_allclose(np.array(strips[-1][0]), want[1], atol=1e-6)
    assert np.array(strips[0][0])[0].tolist() == [0.0, 0.0, 0.0]  # the chain starts at the base
    t_tool, tool = _column(rec, "/robot/tool", "Position3D")
    np.testing.assert_allclose(t_tool, times, atol=2e-9)  # both on the ns grid
    np.testing.assert_allclose(np.array(tool)[:, 0], [s[0][-1] for s in strips], atol=1e-6)


def test_traj_release_and_bottle_flight(traj):
    path, rec = traj
    data = json.loads(path.read_text())
    rel = data["release"]
    t_ev, text = _column(rec, "/robot/events", "Text")
    assert text == [["release (gripper open)"]]
    assert t_ev[0] == pytest.approx(rel["open_time"], abs=1e-6)
    _, (release_point,) = _column(rec, "/robot/release", "Position3D", static=True)
    np.testing.assert_allclose(release_point[0], rel["tool_position"], atol=1e-6)
    t_b, bottle = _column(rec, "/bottle", "Position3D")
    bottle = np.array(bottle)[:, 0]
    assert t_b[0] == pytest.approx(rel["open_time"], abs=1e-6)
    np.testing.assert_allclose(bottle[0], rel["tool_position"], atol=1e-6)
    # the flight ends on the target plane where the planner predicted the landing
    assert bottle[-1, 2] == pytest.approx(data["target"][2], abs=1e-5)
    np.testing.assert_allclose(bottle[-1], data["summary"]["predicted_landing"], atol=5e-3)
    assert np.all(np.diff(t_b) > 0)
    _, (target,) = _column(rec, "/target", "Position3D", static=True)
    np.testing.assert_allclose(target[0], data["target"], atol=1e-6)


def test_dataset_demos_events_and_targets(throw_session, tmp_path):
    from mimic.dataset import load_dataset

    ds = load_dataset(throw_session)
    rec = _view(throw_session, tmp_path / "ds.rrd")
    demos = ds.kept("all")
    names = _entities(rec)
    for demo in demos:
        seq = ds.sequence(demo.id)
        base = "/demos/" + demo.id.replace(":", "\\:")
        assert {f"{base}/effector", f"{base}/trail", f"{base}/target", f"{base}/events"} <= names
        times, pos = _column(rec, f"{base}/effector", "Position3D")
        np.testing.assert_allclose(times, seq[:, IDX["t"]], atol=1e-9)
        np.testing.assert_array_equal(np.array(pos)[:, 0], seq[:, POS].astype(np.float32))
        _, (target,) = _column(rec, f"{base}/target", "Position3D", static=True)
        np.testing.assert_array_equal(target[0], seq[0, TARGET].astype(np.float32))
        t_ev, text = _column(rec, f"{base}/events", "Text")
        assert [t[0] for t in text] == ["motion start", "release", "end"]
        r = release_index(seq[:, IDX["g"]])
        np.testing.assert_allclose(t_ev, seq[[0, r, -1], IDX["t"]], atol=1e-9)


def test_recording_bodies_and_trails(tmp_path):
    from mimic.mocap_sim import simulate_to_file
    from mimic.recording import read_recording

    bag = tmp_path / "s.bag"
    simulate_to_file(bag, 2, seed=3, style="compact")
    rec = _view(bag, tmp_path / "s.rrd")
    recording = read_recording(bag)
    t0 = min(b.times[0] for b in recording.bodies.values())
    for name, body in recording.bodies.items():
        entity = "/bodies/" + "/".join(p for p in name.split("/") if p)
        times, pos = _column(rec, entity, "Position3D")
        ok = body.valid
        assert len(times) == int(ok.sum()) > 0
        np.testing.assert_allclose(times, body.times[ok] - t0, atol=1e-9)
        np.testing.assert_array_equal(np.array(pos)[:, 0], body.positions[ok].astype(np.float32))
        _, (trail,) = _column(rec, f"{entity}/trail", "LineStrip3D", static=True)
        assert len(trail[0]) == int(ok.sum())


def test_view_refusals(traj, tmp_path):
    path, _ = traj
    runner = CliRunner()
    res = runner.invoke(
        app, ["view", str(path.parent / "plan.csv"), "--out", str(tmp_path / "a.rrd")]
    )
    assert res.exit_code == 1 and "Cartesian plan CSV" in res.output
    assert "`mimic view` shows a recording, a dataset folder or a TRAJ.json" in res.output
    res = runner.invoke(app, ["view", str(path), "--out", str(tmp_path / "a.txt")])
    assert res.exit_code == 1 and "ends in .rrd" in res.output
    res = runner.invoke(
        app, ["view", str(tmp_path / "nothing.json"), "--out", str(tmp_path / "b.rrd")]
    )
    assert res.exit_code == 1 and "no such" in res.output
    assert not list(tmp_path.iterdir())


def test_an_rrd_given_to_mimic_is_named(traj, tmp_path):
    path, _ = traj
    rrd = path.parent / "traj.rrd"
    res = CliRunner().invoke(app, ["view", str(rrd), "--out", str(tmp_path / "again.rrd")])
    assert res.exit_code == 1 and "this is a rerun recording (.rrd)" in res.output
