"""temporary"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import typer

#: The options of each command that set a config key, by the command's config model (a stage of
#: ``mimic.config.config_models()``): option name -> key ("section.key" in a nested section;
#: "!key": the flag is the key's negation). A given option overrides the config file's value;
#: tests/test_config_models.py checks that every such option's default is the model's.
OPTION_KEYS: dict[str, tuple[str, dict[str, str]]] = {
    "train": (
        "train",
        {
            "model": "model",
            "hidden": "hidden",
            "epochs": "epochs",
            "lr": "lr",
            "batch_size": "batch_size",
            "seed": "seed",
            "no_time_signal": "!time_signal",
            "absolute": "!residual",
            "input_noise": "input_noise",
            "physics_weight": "physics_weight",
            "val_every": "val_every",
            "select": "select",
            "patience": "patience",
            "threads": "threads",
            "device": "device",
            "precision": "precision",
        },
    ),
    "evaluate": (
        "evaluate",
        {
            "split": "split",
            "robot": "robot_chain",
            "gripper_delay": "robot.gripper_delay_s",
            "gripper_jitter": "robot.gripper_jitter_s",
            "seed": "robot.seed",
            "robot_max": "robot.max_throws",
            "sim_drag": "robot.sim_drag",
        },
    ),
    "sim-throw": (
        "scene",
        {
            "gripper_delay": "gripper.delay_s",
            "gripper_jitter": "gripper.jitter_s",
            "seed": "gripper.seed",
        },
    ),
    "plan": ("robot", {"scale_to_fit": "timing.scale_to_fit"}),
}


def _options(
    ctx: typer.Context, command: str, every: bool = False
) -> tuple[dict[str, Any], dict[str, dict[str, Any]]]:
    """The config keys ``command``'s options set (OPTION_KEYS): (top-level keys, {section: keys}).
    Only the options given on the command line (and not None), unless ``every``."""
    given = _given(ctx)
    top: dict[str, Any] = {}
    sections: dict[str, dict[str, Any]] = {}
    for name, key in OPTION_KEYS[command][1].items():
        value = ctx.params[name]
        if not every and (not given(name) or value is None):
            continue
        if key.startswith("!"):
            key, value = key[1:], not value
        section, _, leaf = key.rpartition(".")
        (sections.setdefault(section, {}) if section else top)[leaf] = value
    return top, sections


def _given(ctx: typer.Context) -> Callable[[str], bool]:
    """``given(name)``: was option ``name`` given on the command line (not left at its default)?
    A given option overrides the config file; one left alone leaves the file's value."""

    def given(name: str) -> bool:
        source = ctx.get_parameter_source(name)  # click's ParameterSource (typer vendors click)
        return source is not None and getattr(source, "name", "") not in ("DEFAULT", "DEFAULT_MAP")

    return given
