"""Every stage's config is a StrictModel with described fields; each default lives once: the
command-line options that set a config key default to the model's value, and the library
functions the models feed default to it too."""

from __future__ import annotations

import inspect
import json
from typing import Any

import pytest
import typer
from pydantic import BaseModel
from typer.testing import CliRunner

from mimic.cli import app
from mimic.cli_options import model_option_list
from mimic.config import StrictModel, load_toml_model
from mimic.config_reference import config_models
from mimic.errors import ConfigError


def _models(model: type[BaseModel], seen: set[type] | None = None) -> list[type[BaseModel]]:
    """``model`` and every model nested in its fields (recursively)."""
    import typing

    seen = set() if seen is None else seen
    if model in seen:
        return []
    seen.add(model)
    out = [model]
    for field in model.model_fields.values():
        stack = [field.annotation]
        while stack:
            t = stack.pop()
            if isinstance(t, type) and issubclass(t, BaseModel):
                out += _models(t, seen)
            stack += list(typing.get_args(t))
    return out


def _default(model: type[BaseModel], key: str) -> Any:
    *sections, leaf = key.split(".")
    for name in sections:
        model = model.model_fields[name].annotation  # type: ignore[assignment]
    return model.model_fields[leaf].get_default(call_default_factory=True)


def _commands() -> dict[str, Any]:
    """The app's commands (typer vendors its own click: duck-typed, not isinstance)."""
    return dict(typer.main.get_command(app).commands)  # type: ignore[attr-defined]


def test_every_stage_has_a_strict_described_model():
    models = config_models()
    assert {"simulate", "preprocess", "train", "evaluate", "robot", "scene"} <= set(models)
    missing = []
    for stage, top in models.items():
        for m in _models(top):
            assert issubclass(m, StrictModel), f"{stage}: {m.__name__} is not a StrictModel"
            for name, field in m.model_fields.items():
                text = field.description or ""
                if not text.strip() or "\n" in text:
                    missing.append(f"{stage}: {m.__name__}.{name}")
    assert not missing, f"fields without a one-line description: {missing}"


def _command_models() -> dict[str, type[BaseModel]]:
    """The commands whose setting options are generated from a config model (mimic.cli_options),
    by the model (a stage of ``config_models()``)."""
    models = config_models()
    return {
        "simulate": models["simulate"],
        "train": models["train"],
        "evaluate": models["evaluate"],
        "plan": models["robot"],
        "sim-throw": models["scene"],
    }


def test_option_defaults_are_the_models():
    """Walk every command's options: an option that sets a config key defaults to the model's
    default (or to None, meaning the model's or the command's); an option named like a key of its
    command's model but not generated from it is a second declaration that could drift."""
    commands = _commands()
    checked = 0
    for name, model in _command_models().items():
        options = {p.name: p for p in commands[name].params if p.param_type_name == "option"}
        generated = {o.param: o for o in model_option_list(model)}
        shown = [p for p in options if p in generated]
        assert shown, f"mimic {name}: no option comes from {model.__name__}"
        for param in shown:
            want = _default(model, generated[param].key)
            got = options[param].default
            if got is None:  # None: "the model's default", or the command decides
                continue
            if isinstance(want, tuple):
                want = ",".join(f"{v:g}" for v in want)
            if isinstance(want, bool):  # a flag turns the default around: never given, False
                assert got is False, f"mimic {name} --{param}: a flag defaulting to {got!r}"
                continue
            assert got == want, f"mimic {name} --{param}: default {got!r}, model {want!r}"
            checked += 1
        shadow = [o for o in options if o in model.model_fields and o not in generated]
        assert not shadow, f"mimic {name}: options {shadow} shadow {model.__name__} keys"
    assert checked >= 20


def test_the_option_keys_are_gone():
    """One declaration per setting: no hand-kept table of option -> key is left in the CLI."""
    import mimic.cli

    assert not hasattr(mimic.cli, "OPTION_KEYS")


def test_simulate_options_are_simconfig_fields():
    """`mimic simulate`'s options are generated from SimConfig: one per field (nested
    [geometry] included), each defaulting to the field's default (a tuple as it is written)."""
    from mimic.cli_options import model_option_list
    from mimic.mocap_sim.config import SimConfig

    options = {p.name: p for p in _commands()["simulate"].params if p.param_type_name == "option"}
    generated = list(model_option_list(SimConfig))
    fields = [k for k, f in SimConfig.model_fields.items() if k != "geometry"]
    assert {o.key for o in generated} >= set(fields) | {"geometry.throw_axis"}
    for opt in generated:
        want = _default(SimConfig, opt.key)
        got = options[opt.param].default
        if isinstance(want, tuple):
            want = ",".join(f"{v:g}" for v in want)
        assert got is None or got == want, f"--{opt.key}: default {got!r}, model {want!r}"
        assert list(opt.flags) == list(options[opt.param].opts) + list(
            options[opt.param].secondary_opts
        )


def test_library_defaults_are_the_models():
    """The Python API's keyword defaults are the models' too; simulate_session takes the model
    itself (no keyword per setting to keep in step)."""
    from mimic.evaluation import evaluate
    from mimic.evaluation.config import EvalConfig
    from mimic.mocap_sim import SimConfig, simulate_session, simulate_to_file

    sig = inspect.signature(simulate_session).parameters
    assert not set(sig) & set(SimConfig.model_fields), "simulate_session repeats SimConfig keys"
    sig_file = inspect.signature(simulate_to_file).parameters
    for key in ("style", "msgtype"):
        assert sig_file[key].default == SimConfig.model_fields[key].get_default(), key
    assert sig_file["fmt"].default == "ros1"
    assert inspect.signature(evaluate).parameters["split"].default == EvalConfig().split


def test_sim_toml_fills_the_model_and_options_override_it(tmp_path):
    cfg = tmp_path / "sim.toml"
    cfg.write_text(
        'demos = 2\nseed = 3\ncamera_rate_hz = 60\nnet = "drop"\n'
        '[geometry]\nthrow_axis = "+y"\nnet_length_m = 3.0\n'
    )
    out = tmp_path / "s.bag"
    res = CliRunner().invoke(
        app, ["simulate", str(out), "--config", str(cfg), "--seed", "5"], catch_exceptions=False
    )
    assert res.exit_code == 0, res.output
    truth = json.loads(out.with_name("s.bag.truth.json").read_text())
    assert truth["seed"] == 5  # the option over the file
    assert truth["n_demos"] == 2 and truth["camera_rate_hz"] == 60.0
    assert truth["net"]["kind"] == "drop" and truth["throw_axis"] == "+y"
    assert "2 demos" in res.output and "seed 5" in res.output


@pytest.mark.parametrize(
    ("text", "says"),
    [
        ("[geometry]\nnet_length = 3.0\n", ("net_length", "net_length_m")),
        ("camera_rate = 60\n", ("camera_rate",)),
        ('demos = "many"\n', ("demos",)),
    ],
)
def test_sim_toml_errors_name_the_key(tmp_path, text, says):
    cfg = tmp_path / "sim.toml"
    cfg.write_text(text)
    res = CliRunner().invoke(app, ["simulate", str(tmp_path / "s.bag"), "--config", str(cfg)])
    assert res.exit_code == 1
    for word in (str(cfg), *says):
        assert word in res.output


def test_renamed_preprocess_key_names_the_new_one(tmp_path):
    from mimic.preprocess.config import SessionConfig

    cfg = tmp_path / "session.toml"
    cfg.write_text("[target]\ndrag_coefficient = 0.1\n")
    with pytest.raises(ConfigError, match="drag_coefficient.*renamed.*drag_k"):
        load_toml_model(cfg, SessionConfig)


def test_eval_toml_and_options(tmp_path):
    from mimic.evaluation.config import load_eval_config

    cfg = tmp_path / "eval.toml"
    cfg.write_text(
        'split = "all"\nrobot_chain = true\n[robot]\nmax_throws = 2\nsim_drag = "mujoco"\n'
    )
    loaded = load_eval_config(cfg)
    assert loaded.split == "all" and loaded.robot.max_throws == 2
    cfg.write_text('[robot]\nsim_drag = "air"\n')
    with pytest.raises(Exception, match="sim_drag"):
        load_eval_config(cfg)


@pytest.mark.parametrize(
    ("text", "new"),
    [
        ("[release]\ntolerance = 0.03\n", "tolerance_rad"),
        ("[collision]\ntable_clearance = 0.02\n", "table_clearance_m"),
        ("[controller]\napproach_speed = 0.5\n", "approach_speed_rad_s"),
    ],
)
def test_renamed_robot_key_names_the_new_one(tmp_path, text, new):
    from mimic.robot import load_robot_config

    cfg = tmp_path / "robot.toml"
    cfg.write_text(text)
    with pytest.raises(ConfigError, match=f"renamed to '{new}'"):
        load_robot_config(cfg)
