"""The config reference (``docs/config.md``), generated from the config models themselves.

Every top-level model of :func:`config_models` (the registry of the stages' configs, kept here,
above every stage, so that ``mimic.config`` stays the base that imports none of them) becomes one
section with a table of its keys as they are written in TOML (``section.key``; nested sections
``a.b.key``), each with its type and value constraints, its default and the field's
``description``. Generating the page from
the models is what keeps it true: a test compares the committed page with :func:`render` and
fails with the command that regenerates it::

    python -m mimic.config_reference > docs/config.md

A field without a description renders with an empty cell (and
:func:`fields_without_description` lists it, so a test can insist that new fields get one).
"""

from __future__ import annotations

import enum
import inspect
import math
import sys
import types
import typing
from collections.abc import Iterator
from dataclasses import dataclass
from typing import Any, TypeGuard

import annotated_types
from pydantic import BaseModel
from pydantic.fields import FieldInfo
from pydantic_core import PydanticUndefined

from mimic.config import StrictModel
from mimic.evaluation.config import EvalConfig
from mimic.mocap_sim.config import SimConfig
from mimic.policies.config import TrainConfig
from mimic.preprocess.config import SessionConfig
from mimic.robot.config import RobotConfig
from mimic.robot_sim.config import SceneConfig

REGENERATE = ".venv/bin/python -m mimic.config_reference > docs/config.md"

_BOUNDS = (
    (annotated_types.Ge, "ge", "≥"),
    (annotated_types.Gt, "gt", ">"),
    (annotated_types.Le, "le", "≤"),
    (annotated_types.Lt, "lt", "<"),
)


@dataclass(frozen=True)
class KeyDoc:
    """One leaf key of a config model, as the reference shows it."""

    key: str  # TOML path, e.g. "resample.rate_hz"
    type: str  # e.g. "float, 10 ≤ x ≤ 1000"
    default: str  # TOML spelling of the default, e.g. "100.0", '"auto"', "[0.05, 0.05]"
    description: str  # the field's description ("" when it has none)


def _is_section(annotation: Any) -> TypeGuard[type[BaseModel]]:
    """A nested model (a TOML table) rather than a value."""
    return inspect.isclass(annotation) and issubclass(annotation, BaseModel)


def type_name(annotation: Any) -> str:
    """A short, readable spelling of a field type: ``float``, ``[float, float]``,
    ``"linear" | "ffill"``, ``float | unset``."""
    origin = typing.get_origin(annotation)
    args = typing.get_args(annotation)
    if annotation is type(None):
        return "unset"
    if origin is typing.Literal:
        return " | ".join(_toml(a) for a in args)
    if origin in (typing.Union, types.UnionType):
        return " | ".join(type_name(a) for a in args)
    if origin is tuple:
        if len(args) == 2 and args[1] is Ellipsis:
            return f"[{type_name(args[0])}, ...]"
        if len(args) > 3 and all(a == args[0] for a in args):
            return f"[{type_name(args[0])} × {len(args)}]"
        return "[" + ", ".join(type_name(a) for a in args) + "]"
    if origin in (list, typing.List):  # noqa: UP006
        return f"[{type_name(args[0])}, ...]" if args else "array"
    if origin in (dict, typing.Dict):  # noqa: UP006
        return "table"
    if inspect.isclass(annotation) and issubclass(annotation, enum.Enum):
        return " | ".join(_toml(m.value) for m in annotation)
    if inspect.isclass(annotation):
        return {"str": "string", "bool": "bool", "int": "int", "float": "float"}.get(
            annotation.__name__, annotation.__name__
        )
    return str(annotation).replace("typing.", "")


def _bounds(field: FieldInfo) -> str:
    """The field's numeric constraints: ``0 < x ≤ 1``, ``≥ 0``, ``< 1`` (empty when none)."""
    lower = upper = None
    for meta in field.metadata:
        for kind, attr, sign in _BOUNDS:
            if isinstance(meta, kind):
                bound = (sign, _toml(getattr(meta, attr)))
                if attr in ("ge", "gt"):
                    lower = bound
                else:
                    upper = bound
    if lower and upper:
        # "a ≤ x ≤ b": the lower bound's sign turned around
        flipped = {"≥": "≤", ">": "<"}[lower[0]]
        return f"{lower[1]} {flipped} x {upper[0]} {upper[1]}"
    one = lower or upper
    return f"{one[0]} {one[1]}" if one else ""


def _toml(value: Any) -> str:
    """A default as it would be written in a TOML file."""
    if value is None:
        return "unset"
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, enum.Enum):
        return _toml(value.value)
    if isinstance(value, str):
        return '"' + value.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(value, float):
        if math.isinf(value):
            return "inf" if value > 0 else "-inf"
        return repr(value)
    if isinstance(value, int):
        return str(value)
    if isinstance(value, (tuple, list)):
        return "[" + ", ".join(_toml(v) for v in value) + "]"
    if isinstance(value, dict):
        return "{" + ", ".join(f"{k} = {_toml(v)}" for k, v in value.items()) + "}"
    return str(value)


def _default(field: FieldInfo) -> str:
    if field.default is PydanticUndefined and field.default_factory is None:
        return "required"
    return _toml(field.get_default(call_default_factory=True))


def iter_keys(model: type[BaseModel], prefix: str = "") -> Iterator[KeyDoc]:
    """Every leaf key of ``model`` in declaration order, nested sections expanded in place."""
    for name, field in model.model_fields.items():
        key = f"{prefix}{field.alias or name}"
        if _is_section(field.annotation):
            yield from iter_keys(field.annotation, prefix=f"{key}.")
            continue
        kind = type_name(field.annotation)
        bounds = _bounds(field)
        yield KeyDoc(
            key=key,
            type=f"{kind}, {bounds}" if bounds else kind,
            default=_default(field),
            description=" ".join((field.description or "").split()),
        )


def config_models() -> dict[str, type[StrictModel]]:
    """The top-level config model of every stage, by stage name: what a TOML file of that stage
    fills (the reference's sections, in this order)."""
    return {
        "simulate": SimConfig,
        "preprocess": SessionConfig,
        "train": TrainConfig,
        "evaluate": EvalConfig,
        "robot": RobotConfig,
        "scene": SceneConfig,
    }


def fields_without_description() -> list[str]:
    """``model: key`` of every leaf field of every config model that has no description."""
    return [
        f"{name}: {k.key}"
        for name, model in config_models().items()
        for k in iter_keys(model)
        if not k.description
    ]


def _cell(text: str) -> str:
    """Text safe in a Markdown table cell."""
    return text.replace("|", "\\|").replace("\n", " ")


def _summary(model: type[BaseModel]) -> str:
    """The first paragraph of the model's docstring, on one line."""
    doc = inspect.getdoc(model) or ""
    return " ".join(doc.split("\n\n")[0].split())


def render_model(name: str, model: type[BaseModel]) -> str:
    """One model's section: heading, summary, the sections' summaries and the key table."""
    lines = [f"## {name}", "", f"`{model.__module__}.{model.__qualname__}`: {_summary(model)}", ""]
    sections = [
        (field.alias or key, field.annotation)
        for key, field in model.model_fields.items()
        if _is_section(field.annotation)
    ]
    if sections:
        lines += [f"- `[{key}]`: {_summary(sub)}" for key, sub in sections]
        lines.append("")
    lines += ["| key | type | default | description |", "| --- | --- | --- | --- |"]
    for k in iter_keys(model):
        lines.append(
            f"| `{k.key}` | {_cell(k.type)} | `{_cell(k.default)}` | {_cell(k.description)} |"
        )
    return "\n".join(lines) + "\n"


def render() -> str:
    """The whole reference page (Markdown), every model of ``config_models()`` in its order."""
    models = config_models()
    head = [
        "# Config reference",
        "",
        f"<!-- Generated from the config models by `{REGENERATE}`; do not edit by hand. -->",
        "",
        "Every config file is TOML. Every key is optional and has the default below; unknown keys,",
        'wrong types (`rate_hz = true`, `rate_hz = "100"`; an integer is fine for a float), NaN',
        "and infinities are errors that name the file and the key. A key `a.b` is the key `b` of",
        "the table `[a]`. `unset` means the key is left out (the description says what is used",
        "then). Units are in the key names and descriptions: metres, seconds, radians unless a",
        "key says `_deg`.",
        "",
        *[f"- [{name}](#{name.lower()})" for name in models],
        "",
        "",
    ]
    body = "\n".join(render_model(n, m) for n, m in models.items())
    return "\n".join(head) + body


def main() -> None:
    """Print the reference page (``python -m mimic.config_reference > docs/config.md``)."""
    sys.stdout.buffer.write(render().encode("utf-8"))
    sys.stdout.flush()


if __name__ == "__main__":
    main()
