"""`mimic simulate`'s options come from SimConfig's fields (mimic.cli_options): a new setting is
one field, and it shows on --help and reaches the config without another edit."""

from __future__ import annotations

import json
import subprocess
import sys
from typing import Any, Literal

import pytest
import typer
from pydantic import Field, model_validator
from typer.testing import CliRunner

from mimic.cli import app, friendly_errors, simulate_command
from mimic.cli_options import given_settings, model_option_list, model_options
from mimic.config import StrictModel, override
from mimic.errors import ConfigError
from mimic.mocap_sim import SimConfig, truth_path

#: every option name the docs, the README and earlier releases use
DOCUMENTED = (
    "--demos -n --seed --style --format --aborted --occluded --camera-rate --dropout "
    "--occlusions --msgtype --family --drag-k --net --net-position --net-slope --catch-delay "
    "--stamp-clock --clock-drift-ppm --marker-offset --throw-axis --datum --position-noise "
    "--y-up --tumbling --forward-fill --window --force --config -c"
).split()


class _Extended(SimConfig):
    """SimConfig plus one setting, as a contributor would add it: a field and nothing else
    (here one the simulator can observe: a camera rate in kHz that sets camera_rate_hz)."""

    camera_rate_khz: float | None = Field(
        None, description="Mocap camera rate in kHz (sets camera_rate_hz; None: that key)."
    )

    @model_validator(mode="after")
    def _khz(self) -> _Extended:
        if self.camera_rate_khz is None:
            return self
        return self.model_copy(update={"camera_rate_hz": self.camera_rate_khz * 1000.0})


def _app(model: type[SimConfig]) -> typer.Typer:
    extended = typer.Typer(add_completion=False, rich_markup_mode=None)
    extended.command("simulate")(simulate_command(model))
    extended.command("other")(lambda: None)  # two commands: `simulate` stays a subcommand
    return extended


def test_a_new_field_is_a_new_option_that_reaches_the_session(tmp_path):
    runner = CliRunner()
    extended = _app(_Extended)
    help_text = runner.invoke(extended, ["simulate", "--help"], terminal_width=200).output
    assert "--camera-rate-khz" in help_text and "Mocap camera rate in kHz" in help_text
    plain = runner.invoke(app, ["simulate", "--help"], terminal_width=200).output
    assert "--camera-rate-khz" not in plain  # the real command: SimConfig's fields only
    out = tmp_path / "s.bag"
    res = runner.invoke(
        extended, ["simulate", str(out), "-n", "1", "--camera-rate-khz", "0.24"], terminal_width=200
    )
    assert res.exit_code == 0, res.output
    truth = json.loads(truth_path(out).read_text())
    assert truth["camera_rate_hz"] == 240.0 and "240 Hz" in res.output
    # the new key is a config-file key too, and the option overrides it
    cfg = tmp_path / "sim.toml"
    cfg.write_text("demos = 1\ncamera_rate_khz = 0.06\n")
    out2 = tmp_path / "t.bag"
    res = runner.invoke(extended, ["simulate", str(out2), "-c", str(cfg)], terminal_width=200)
    assert res.exit_code == 0, res.output
    assert json.loads(truth_path(out2).read_text())["camera_rate_hz"] == 60.0


def test_every_documented_option_name_is_kept():
    command = typer.main.get_command(app).commands["simulate"]  # type: ignore[attr-defined]
    names = {n for p in command.params for n in (*p.opts, *p.secondary_opts)}
    assert set(DOCUMENTED) <= names, sorted(set(DOCUMENTED) - names)


def test_every_simconfig_field_is_an_option():
    keys = {o.key for o in model_option_list(SimConfig)}
    top = {k for k in SimConfig.model_fields if k != "geometry"}
    nested = {f"geometry.{k}" for k in SimConfig.model_fields["geometry"].annotation.model_fields}
    assert keys == top | nested


# --- the builder on its own model -------------------------------------------------------------


class _Inner(StrictModel):
    at_xy: tuple[float, float] = Field((1.0, 2.0), description="A point (m).")


class _Knobs(StrictModel):
    rate_hz: float = Field(100.0, ge=1.0, description="A rate (Hz).")
    span: float | tuple[float, float] | None = Field(
        None, description="One value or LO:HI.", json_schema_extra={"metavar": "V|LO:HI"}
    )
    smooth: bool = Field(True, description="Smooth it.")
    count: int = Field(3, description="How many.", json_schema_extra={"cli": ["--count", "-k"]})
    table: dict[str, str] = Field(default_factory=dict, description="Config-file only.")
    inner: _Inner = Field(_Inner(), description="A nested section.")


def _knobs_app() -> typer.Typer:
    knobs = typer.Typer(add_completion=False, rich_markup_mode=None)

    @knobs.command("run")
    @friendly_errors
    @model_options(_Knobs)
    def run(ctx: typer.Context, **settings: object) -> None:
        top, sections = given_settings(ctx, _Knobs)
        typer.echo(override(_Knobs(), top, sections).model_dump_json())

    knobs.command("other")(lambda: None)
    return knobs


def _run(*args: str) -> tuple[int, str]:
    res = CliRunner().invoke(_knobs_app(), ["run", *args], terminal_width=200)
    return res.exit_code, res.output


@pytest.mark.parametrize(
    ("args", "want"),
    [
        ((), {}),
        (("--rate-hz", "50", "-k", "7"), {"rate_hz": 50.0, "count": 7}),
        (("--span", "0.5"), {"span": 0.5}),
        (("--span", "0.1:0.3"), {"span": [0.1, 0.3]}),
        (("--span", "0.1,0.3"), {"span": [0.1, 0.3]}),
        (("--no-smooth",), {"smooth": False}),
        (("--at-xy", "-3,4"), {"inner": {"at_xy": [-3.0, 4.0]}}),
    ],
)
def test_options_set_only_what_is_given(args, want):
    code, output = _run(*args)
    assert code == 0, output
    got = json.loads(output)
    default = json.loads(_Knobs().model_dump_json())
    for key, value in want.items():
        if isinstance(value, dict):
            default[key].update(value)
        else:
            default[key] = value
    assert got == default


def test_bounds_types_and_malformed_numbers_are_refused():
    code, output = _run("--rate-hz", "0.5")  # below ge=1: click's range, a usage error
    assert code == 2 and "--rate-hz" in output
    code, output = _run("--span", "1:2:3")
    assert code == 1 and "--span takes V|LO:HI, got '1:2:3'" in output
    code, output = _run("--at-xy", "x,y")
    assert code == 1 and "--at-xy" in output
    code, output = _run("--table", "a")  # a table is not an option
    assert code == 2 and "No such option" in output
    help_text = _run("--help")[1]
    assert "[default: 1,2]" in help_text and "[default: 100.0; x>=1.0]" in help_text


def test_two_fields_with_one_flag_are_refused():
    class Clash(StrictModel):
        a: int = Field(1, description="A.", json_schema_extra={"cli": "--same"})
        b: int = Field(2, description="B.", json_schema_extra={"cli": "--same"})

    with pytest.raises(ValueError, match="--same"):
        model_options(Clash)


# --- a command's own flags, a subset of keys, a choice of words --------------------------------


class _Chosen(StrictModel):
    mode: Literal["fast", "slow"] = Field("fast", description="How (fast or slow).")
    residual: bool = Field(True, description="Predict the change.")
    hidden: int = Field(8, description="Not exposed.")
    inner: _Inner = Field(_Inner(), description="A nested section.")


def _chosen_app(**decorator: Any) -> typer.Typer:
    chosen = typer.Typer(add_completion=False, rich_markup_mode=None)

    @chosen.command("run")
    @friendly_errors
    @model_options(_Chosen, **decorator)
    def run(ctx: typer.Context, **settings: object) -> None:
        top, sections = given_settings(ctx, _Chosen)
        typer.echo(json.dumps({"top": top, "sections": sections}))

    chosen.command("other")(lambda: None)
    return chosen


def _run_chosen(args: list[str], **decorator: Any) -> tuple[int, str]:
    res = CliRunner().invoke(_chosen_app(**decorator), ["run", *args], terminal_width=200)
    return res.exit_code, res.output


def test_own_flags_subset_and_unset_defaults():
    kw: dict[str, Any] = {
        "only": ("mode", "residual", "inner.at_xy"),
        "flags": {"residual": "--absolute", "inner.at_xy": ["--at", "-a"]},
        "unset": ("mode",),
    }
    code, output = _run_chosen(["--absolute", "-a", "1,2", "--mode", "slow"], **kw)
    assert code == 0, output
    assert json.loads(output) == {
        "top": {"residual": False, "mode": "slow"},
        "sections": {"inner": {"at_xy": [1.0, 2.0]}},
    }
    help_text = _run_chosen(["--help"], **kw)[1]
    assert "--hidden" not in help_text and "--no-residual" not in help_text
    assert "This flag sets residual = false." in help_text
    assert "[default: fast]" not in help_text  # unset: the command says what leaving it means
    assert "[default: fast]" in _run_chosen(["--help"])[1]
    assert "--no-residual" in _run_chosen(["--help"])[1]  # the field's own flag, turned around


def test_a_choice_of_words_is_checked_by_the_model():
    code, output = _run_chosen(["--mode", "sideways"])
    assert code == 0  # the option is text; the model refuses it where the config is built
    with pytest.raises(ConfigError, match="mode.*sideways"):
        override(_Chosen(), json.loads(output)["top"])


def test_bad_declarations_are_refused_at_import():
    with pytest.raises(ValueError, match="no option for"):
        model_options(_Chosen, only=("mode", "nothing"))
    with pytest.raises(ValueError, match="--mode"):
        _clash = typer.Option("x", "--mode", help="The command's own.")

        @model_options(_Chosen)
        def cmd(ctx: typer.Context, other: str = _clash, **settings: object) -> None:
            """Nothing."""


def test_help_imports_no_command_module():
    """`mimic --help` lists every command without importing the command groups' modules (nor
    torch, which the policies' commands need): the list comes from mimic.cli.COMMANDS."""
    code = (
        "import sys\n"
        "from typer.testing import CliRunner\n"
        "from mimic.cli import COMMANDS, app\n"
        "res = CliRunner().invoke(app, ['--help'])\n"
        "assert res.exit_code == 0, res.output\n"
        "assert all(name in res.output for name in COMMANDS), res.output\n"
        "loaded = sorted(m for m in sys.modules if m.startswith('mimic.cli.') or m == 'torch')\n"
        "print(loaded)\n"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True
    ).stdout
    assert out.strip() == "['mimic.cli.present']", out


def test_python_dash_m_runs_the_app(tmp_path):
    out = subprocess.run(
        [sys.executable, "-m", "mimic.cli", "--version"],
        capture_output=True,
        text=True,
        check=True,
    ).stdout
    assert out.startswith("mimic ")
