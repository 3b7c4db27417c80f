"""`mimic preprocess --bodies NAME=MARKER,...` ([bodies] markers): a C3D session whose markers
lost their 'Subject:' prefixes gives, with the marker sets named, the same demonstrations as the
file with prefixes; the roles come from the names or, failing that, from the motion."""

from __future__ import annotations

import ezc3d
import numpy as np
import pytest
from typer.testing import CliRunner

from mimic.cli import app
from mimic.dataset import load_dataset

SETS = {"TrashPickup": "T", "Bottle": "B", "CatchNet": "N"}


@pytest.fixture(scope="module")
def c3d_pair(tmp_path_factory):
    """A simulated C3D session and a copy whose labels are T1..T4, B1..B4, N1..N4."""
    from mimic.mocap_sim import simulate_to_file

    d = tmp_path_factory.mktemp("c3d-bodies")
    simulate_to_file(d / "session.c3d", 6, seed=1, style="compact", fmt="c3d")
    c = ezc3d.c3d(str(d / "session.c3d"))
    labels = c["parameters"]["POINT"]["LABELS"]["value"]
    body, marker = zip(*(label.split(":") for label in labels), strict=True)
    assert set(body) == set(SETS)  # the simulator prefixes every marker with its body
    plain = [SETS[b] + m.removeprefix("m") for b, m in zip(body, marker, strict=True)]
    c["parameters"]["POINT"]["LABELS"]["value"] = plain
    c.write(str(d / "plain.c3d"))
    res = _preprocess(d / "session.c3d", d / "ds-prefixed")
    assert res.exit_code == 0, res.output
    return d, load_dataset(d / "ds-prefixed")


def _preprocess(src, out, *bodies):
    argv = ["preprocess", str(src), "--out", str(out), "--no-figures"]
    for spec in bodies:
        argv += ["--bodies", spec]
    return CliRunner().invoke(app, argv, terminal_width=200)


def _same_demos(a, b):
    assert [d.id.split(":")[-1] for d in a.kept()] == [d.id.split(":")[-1] for d in b.kept()]
    assert len(a.kept()) >= 5
    for da, db in zip(a.kept(), b.kept(), strict=True):
        np.testing.assert_allclose(a.sequence(da.id), b.sequence(db.id), atol=1e-9)


def test_plain_markers_are_refused_without_sets(c3d_pair):
    d, _ = c3d_pair
    res = _preprocess(d / "plain.c3d", d / "none")
    assert res.exit_code == 1
    assert "no 'Subject:' prefix" in res.output and not (d / "none").exists()


def test_named_sets_give_the_prefixed_sessions_demos(c3d_pair):
    d, prefixed = c3d_pair
    sets = [f"{name}={','.join(f'{p}{i}' for i in range(1, 5))}" for name, p in SETS.items()]
    res = _preprocess(d / "plain.c3d", d / "ds-named", *sets)
    assert res.exit_code == 0, res.output
    ds = load_dataset(d / "ds-named")
    assert ds.meta["config"]["bodies"]["markers"]["Bottle"] == ["B1", "B2", "B3", "B4"]
    _same_demos(prefixed, ds)


def test_sets_of_other_names_get_their_roles_from_the_motion(c3d_pair):
    d, prefixed = c3d_pair
    sets = ["Net=N1,N2,N3,N4", "Tool=T1,T2,T3,T4", "Ball=B1,B2,B3,B4"]
    res = _preprocess(d / "plain.c3d", d / "ds-inferred", *sets)
    assert res.exit_code == 0, res.output
    assert "inferred from the motion: effector = 'Tool', object = 'Ball', net = 'Net'" in " ".join(
        res.output.split()
    )
    _same_demos(prefixed, load_dataset(d / "ds-inferred"))


def test_sets_do_not_apply_to_a_bag(tmp_path):
    from mimic.mocap_sim import simulate_to_file

    simulate_to_file(tmp_path / "s.bag", 2, seed=0, style="compact")
    res = _preprocess(tmp_path / "s.bag", tmp_path / "ds", "Tool=T1,T2,T3")
    assert res.exit_code == 1
    assert "name the markers of C3D and Qualisys 3D recordings" in res.output
    res = _preprocess(tmp_path / "s.bag", tmp_path / "ds", "Tool=T1,T2")
    assert res.exit_code == 2 and "three or more markers" in res.output


def test_marker_sets_in_the_session_toml(tmp_path):
    from mimic.errors import ConfigError
    from mimic.preprocess import load_session_config

    good = tmp_path / "good.toml"
    good.write_text('[bodies.markers]\nTool = ["T1", "T2", "T3"]\n')
    assert load_session_config(good).bodies.markers == {"Tool": ["T1", "T2", "T3"]}
    bad = tmp_path / "bad.toml"
    bad.write_text('[bodies.markers]\nTool = ["T1", "T2"]\n')
    with pytest.raises(ConfigError, match="three or more markers"):
        load_session_config(bad)
