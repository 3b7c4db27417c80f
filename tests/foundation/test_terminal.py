"""Terminal output that fits (issue 23): tables never cut a number at 80 columns or through a pipe,
--help keeps `[robot]` and whole words, --target X Y Z explains itself, config typos suggest the
key, swapped inputs are recognised, metrics carry units and every inf its reason. Everything
through the CLI (typer's CliRunner: a pipe, 80 columns) where a command is what a user runs."""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from rich.console import Console
from typer.testing import CliRunner

from mimic import cli
from mimic.cli import app

WIDTH = 80


@pytest.fixture
def narrow(monkeypatch):
    """The CLI's consoles at 80 columns, as through `make` or a pipe; COLUMNS for click's help."""
    monkeypatch.setenv("COLUMNS", str(WIDTH))
    monkeypatch.setattr(cli.console, "width", WIDTH)
    monkeypatch.setattr(cli.err_console, "width", WIDTH)
    return CliRunner()


def invoke(runner: CliRunner, argv: list[str]):
    return runner.invoke(app, argv, terminal_width=WIDTH)


def _fits(text: str) -> None:
    assert "…" not in text, text
    long = [line for line in text.splitlines() if len(line) > WIDTH]
    assert not long, long


# --- tables --------------------------------------------------------------------------------------


def _render(tables) -> str:
    buf = io.StringIO()
    con = Console(file=buf, width=WIDTH, force_terminal=False)
    for t in tables:
        con.print(t)
    return buf.getvalue()


def test_wide_table_is_split_with_every_number_whole():
    from mimic.terminal import fitted_tables

    headers = ["model", "split", *[f"{m}_error_robust" for m in "abcdefghij"]]
    rows = [["gru", "val", *[f"{0.123456 + i:.6g}" for i in range(10)]] for _ in range(3)]
    tables = fitted_tables(headers, rows, WIDTH, title="Evaluation", key=2)
    assert len(tables) > 1  # split, not squeezed
    text = _render(tables)
    _fits(text)
    for value in rows[0][2:]:
        assert value in text  # every number whole
    for h in headers:
        assert h in text  # every header word whole (no header word is cut)
    assert text.count("gru") == 3 * len(tables)  # the key columns repeat in each table


def test_demo_tables_fit_80_columns():
    from mimic.end_to_end.demo import _print_table

    df = pd.DataFrame(
        [
            {
                "throw": i,
                "target_x": 1.5571,
                "target_y": -0.1271,
                "target_z": -0.7291,
                "method": "retime",
                "status": "plane",
                "landed_x": 0.6241,
                "landed_y": -0.22,
                "landed_z": -0.729,
                "miss_m": 0.9352,
                "release_s": 1.0123,
                "release_speed": 2.2345,
            }
            for i in range(3)
        ]
    )
    buf = io.StringIO()
    _print_table(Console(file=buf, width=WIDTH), df, "Throws to new targets")
    text = buf.getvalue()
    _fits(text)
    for col in df.columns:
        assert col in text
    assert "0.9352" in text and "2.235" in text


def test_inspect_keeps_topic_names_whole(narrow, throw_session):
    bag = throw_session.parent / "session.bag"
    res = invoke(narrow, ["inspect", str(bag)])
    assert res.exit_code == 0, res.output
    _fits(res.output)
    for topic in ("/mocap_node/Bottle/Odom", "/mocap_node/TrashPickup/Odom"):
        assert topic in res.output


# --- help ---------------------------------------------------------------------------------------


def _commands() -> list[str]:
    import typer.main

    group = typer.main.get_command(app)
    return sorted(group.commands)  # type: ignore[attr-defined]


@pytest.mark.parametrize("command", _commands())
def test_help_fits_80_columns_with_whole_words(narrow, command):
    res = invoke(narrow, [command, "--help"])
    assert res.exit_code == 0, res.output
    _fits(res.output)


def test_command_list_is_not_cut(narrow):
    res = invoke(narrow, ["--help"])
    assert res.exit_code == 0, res.output
    _fits(res.output)
    commands = res.output.split("Commands:")[1]
    assert "..." not in commands, commands  # click cuts a long first sentence with "..."
    assert len(commands.strip().splitlines()) == len(_commands())


def test_help_keeps_bracketed_toml_names(narrow):
    res = invoke(narrow, ["evaluate", "--help"])
    assert "[robot]" in res.output
    res = invoke(narrow, ["rollout", "--help"])
    assert "--target X Y Z" in res.output and "QX QY QZ QW" in res.output


# --- --target X Y Z -----------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("args", "says"),
    [
        (["-1.8,0.0,-1.0"], ("3 numbers separated by spaces", "not commas", "-1.8 0.0 -1.0")),
        (["1", "2"], ("3 numbers separated by spaces", "--out was taken as a number")),
        (["1", "x", "2"], ("'x' is not a number",)),
    ],
)
def test_target_takes_three_numbers_separated_by_spaces(narrow, tmp_path, args, says):
    res = invoke(narrow, ["rollout", str(tmp_path), "--target", *args, "--out", "p.csv"])
    assert res.exit_code == 2
    flat = " ".join(res.output.split())
    for s in says:
        assert s in flat, res.output


def test_sim_throw_target_explains_commas(narrow, tmp_path):
    res = invoke(narrow, ["sim-throw", str(tmp_path / "t.json"), "--target", "1,2,3", "a", "b"])
    assert res.exit_code == 2
    assert "not commas" in " ".join(res.output.split())


# --- config typos --------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("text", "says"),
    [
        ("[split]\ndatum_x = [0.0, 0.0]\n", ("split.datum_x", "did you mean `datum_xy`?", "mode")),
        ("[event]\n", ("did you mean `events`?", "the keys of the top level are: bodies")),
    ],
)
def test_session_config_typo_suggests_the_key(tmp_path, text, says):
    from mimic.config import load_toml_model
    from mimic.errors import ConfigError
    from mimic.preprocess.config import SessionConfig

    path = tmp_path / "session.toml"
    path.write_text(text)
    with pytest.raises(ConfigError) as err:
        load_toml_model(path, SessionConfig)
    for s in says:
        assert s in str(err.value)


def test_robot_config_typo_through_the_cli(narrow, tmp_path):
    cfg = tmp_path / "robot.toml"
    cfg.write_text("[limits]\nacceleration_deg_s = 100\n")
    res = invoke(narrow, ["plan", str(tmp_path / "p.csv"), "--config", str(cfg), "--out", "t.json"])
    assert res.exit_code == 1
    flat = " ".join(res.output.split())
    assert "did you mean `acceleration_deg_s2`?" in flat
    assert "the keys of [limits] are:" in flat and "velocity_deg_s" in flat


def test_override_typo_names_the_key():
    from mimic.config import override
    from mimic.errors import ConfigError
    from mimic.preprocess.config import SessionConfig

    with pytest.raises(ConfigError, match="did you mean `datum_xy`"):
        override(SessionConfig(), {}, {"split": {"datum_x": (0.0, 0.0)}})


# --- swapped inputs ------------------------------------------------------------------------------


def _plan_csv(path: Path, scale: float = 1.0) -> Path:
    from mimic.plan import CartesianPlan, write_plan_csv

    n = 50
    t = np.arange(n) * 0.01
    pos = np.column_stack([t, 0 * t, t / 2]) * scale
    quat = np.tile([0.0, 0.0, 0.0, 1.0], (n, 1))
    release = (t > 0.3).astype(float)
    write_plan_csv(CartesianPlan(t, pos, quat, release, np.array([-1.6, 0.1, -1.0]) * scale), path)
    return path


def test_plan_csv_given_to_sim_throw(narrow, tmp_path):
    plan = _plan_csv(tmp_path / "plan.csv")
    res = invoke(narrow, ["sim-throw", str(plan)])
    assert res.exit_code == 1
    flat = " ".join(res.output.split())
    assert "not valid JSON" not in flat
    assert "Cartesian plan CSV" in flat and "mimic plan" in flat and "mimic rollout" in flat


def test_trajectory_given_to_plan(narrow, tmp_path):
    traj = tmp_path / "traj.json"
    traj.write_text('{"format": "mimic-joint-trajectory", "version": 1}')
    res = invoke(narrow, ["plan", str(traj), "--out", str(tmp_path / "t2.json")])
    assert res.exit_code == 1
    flat = " ".join(res.output.split())
    assert f"error: {traj}: not a mimic plan" in flat and "mimic sim-throw" in flat


def test_missing_folder_as_dataset(narrow, tmp_path):
    res = invoke(narrow, ["train", str(tmp_path / "nothere"), "--out", str(tmp_path / "r")])
    assert res.exit_code == 1
    flat = " ".join(res.output.split())
    assert "no such dataset folder" in flat and "mimic preprocess" in flat


def test_run_folder_as_dataset(narrow, tmp_path, tiny_gru_run):
    res = invoke(narrow, ["train", str(tiny_gru_run), "--out", str(tmp_path / "r")])
    assert res.exit_code == 1
    flat = " ".join(res.output.split())
    assert "run folder" in flat and "mimic rollout" in flat


def test_plan_in_millimetres(narrow, tmp_path):
    plan = _plan_csv(tmp_path / "mm.csv", scale=1000.0)
    res = invoke(narrow, ["plan", str(plan), "--out", str(tmp_path / "t.json")])
    assert res.exit_code == 1
    flat = " ".join(res.output.split())
    assert f"error: {plan}: " in flat and "millimetres" in flat and "1000" in flat


def test_plan_errors_name_the_file(narrow, tmp_path):
    plan = _plan_csv(tmp_path / "far.csv", scale=4.0)  # 2 m of tool travel: out of reach
    res = invoke(
        narrow, ["plan", str(plan), "--method", "exact", "--out", str(tmp_path / "t.json")]
    )
    assert res.exit_code == 1
    assert res.output.startswith(f"error: {plan}: "), res.output


# --- evaluate: units, inf ------------------------------------------------------------------------


def test_evaluate_prints_units(narrow, tiny_gru_run, throw_session):
    res = invoke(narrow, ["evaluate", str(tiny_gru_run), "--dataset", str(throw_session)])
    assert res.exit_code == 0, res.output
    _fits(res.output.split("\n", 2)[2])  # the table and below (the first lines are paths)
    lines = {line.split("│")[1].strip(): line for line in res.output.splitlines() if "│" in line}
    assert lines["position_error"].rstrip("│ ").endswith("m")
    assert "rad" in lines["rotation_error"]
    assert "share of rollouts" in lines["release_rate"]


def test_infinite_metrics_say_why():
    from mimic.evaluation.evaluate import METRIC_KEYS, METRIC_UNITS, EvalResult

    assert set(METRIC_UNITS) == set(METRIC_KEYS)
    per_demo = pd.DataFrame(
        {
            "released": [True, False, True],
            "throw_error": [0.1, np.inf, 0.2],
            "throw_error_robust": [0.1, np.inf, 0.2],
            "target_miss": [0.1, np.inf, 0.2],
        }
    )
    metrics = {k: 0.5 for k in METRIC_KEYS}
    metrics.update(throw_error=np.inf, throw_error_robust=np.inf, target_miss=np.inf)
    res = EvalResult(metrics=metrics, per_demo=per_demo, n_demos=3)
    reasons = res.infinite_reasons()
    assert len(reasons) == 3
    assert reasons[0].startswith("throw_error is inf: 1 of 3 rollouts has no landing")
    assert "never releases" in reasons[0] and "throw_error_released" in reasons[0]
    assert "per-demo CSV" in reasons[1]
    assert "target_miss_released" in reasons[2]


def test_mimic_files_given_to_inspect(narrow, tmp_path, tiny_gru_run):
    plan = _plan_csv(tmp_path / "plan.csv")
    res = invoke(narrow, ["inspect", str(plan), str(tiny_gru_run)])
    assert res.exit_code == 1
    flat = " ".join(res.output.split())
    assert f"{plan}: not a recording: this is a Cartesian plan CSV" in flat
    assert f"{tiny_gru_run}: not a recording: this is a run folder" in flat


# --- --bodies NAME=MARKER,... -----------------------------------------------------------------


def test_inspect_bodies_names_marker_sets(narrow, real_dir):
    c3d = real_dir / "c3d_qualisys_fullbody_forceplates_200hz.c3d"  # no 'Subject:' prefixes
    res = invoke(narrow, ["inspect", str(c3d)])
    assert "--bodies NAME=MARKER,MARKER,MARKER" in " ".join(res.output.split())
    argv = ["inspect", str(c3d), "--bodies", "Pelvis=L_IAS,L_IPS,R_IPS,R_IAS"]
    res = invoke(narrow, [*argv, "--bodies", "Chest=SNJ,SXS,TV8"])
    assert res.exit_code == 0, res.output
    _fits(res.output)
    rows = [line for line in res.output.splitlines() if line.startswith("│")]
    assert [r.split("│")[1].strip() for r in rows] == ["Pelvis", "Chest"]
    assert all("340" in r and "200.00" in r for r in rows)


def test_inspect_bodies_form_is_explained(narrow, tmp_path):
    res = invoke(narrow, ["inspect", str(tmp_path / "x.c3d"), "--bodies", "Pelvis=L_IAS"])
    assert res.exit_code == 2
    assert "NAME=MARKER,MARKER,MARKER" in " ".join(res.output.split())
