"""`mimic simulate`'s options come from SimConfig's fields (mimic.cli_options): a new setting is
one field, and it shows on --help and reaches the config without another edit."""

from __future__ import annotations

import json

import pytest
import typer
from pydantic import Field, model_validator
from typer.testing import CliRunner

from mimic.cli import app, friendly_errors, simulate_command
from mimic.cli_options import given_settings, model_option_list, model_options
from mimic.config import StrictModel, override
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
