"""Arguments the commands share that no config field declares: several numbers in one option
(``--target X Y Z``), marker sets of rigid bodies (``--bodies NAME=M1,M2,M3``) and an
architecture's own settings (``--arch KEY=VALUE``). Each turns a malformed value into a usage
error that shows how to write it."""

from __future__ import annotations

import json
from collections.abc import Callable
from typing import Any

import typer

from mimic.errors import ConfigError


def _floats(opt: str, n: int, example: str, items: list[str]) -> tuple[float, ...]:
    """``items`` as floats, or a BadParameter saying how to write ``opt``'s ``n`` numbers."""
    how = f"{opt} takes {n} numbers separated by spaces ({opt} {example})"
    commas = [v for v in items if "," in v]
    if commas:
        raise typer.BadParameter(
            f"{how}, not commas: {commas[0]!r} is one argument; "
            f"write {opt} {' '.join(commas[0].replace(',', ' ').split())}"
        )
    options = [v for v in items if v.startswith("--")]
    if options:
        raise typer.BadParameter(
            f"{how}; got {' '.join(items)!r}: {options[0]} was taken as a number "
            f"(fewer than {n} numbers were given)"
        )
    out = []
    for v in items:
        try:
            out.append(float(v))
        except ValueError:
            raise typer.BadParameter(f"{how}; {v!r} is not a number") from None
    return tuple(out)


def numbers_callback(names: str, example: str) -> Callable[[Any, Any, Any], Any]:
    """A callback for an option of several numbers (``--target X Y Z``): the values arrive as
    strings and become floats here, so that a comma list or a missing number gets a message that
    says how to write them instead of "unable to parse string as a number"."""
    n = len(names.split())

    def parse(ctx: Any, param: Any, value: Any) -> tuple[float, ...] | None:
        if value is None:
            return None
        opt = param.opts[0] if param is not None and param.opts else "option"
        return _floats(opt, n, example, [str(v) for v in value])

    return parse


def marker_sets(specs: list[str] | None) -> dict[str, list[str]] | None:
    """``--bodies NAME=MARKER,MARKER,...`` (repeated) as {name: [marker labels]}; a bad one is a
    usage error that shows the form."""
    if not specs:
        return None
    sets: dict[str, list[str]] = {}
    for spec in specs:
        name, eq, labels = spec.partition("=")
        markers = [m.strip() for m in labels.split(",") if m.strip()]
        if not eq or not name.strip() or len(markers) < 3:
            raise typer.BadParameter(
                f"{spec!r}: write NAME=MARKER,MARKER,MARKER (a body needs three or more markers, "
                "separated by commas, no spaces), e.g. --bodies Tool=T1,T2,T3",
                param_hint="--bodies",
            )
        if name.strip() in sets:
            raise typer.BadParameter(f"body {name.strip()!r} given twice", param_hint="--bodies")
        sets[name.strip()] = markers
    return sets


def arch_settings(items: list[str]) -> dict[str, Any]:
    """``--arch KEY=VALUE`` options as a dict (values read as JSON numbers/booleans, else text)."""
    out: dict[str, Any] = {}
    for item in items:
        key, sep, text = item.partition("=")
        if not sep or not key:
            raise ConfigError(f"--arch {item!r}: expected KEY=VALUE")
        try:
            out[key] = json.loads(text)
        except json.JSONDecodeError:
            out[key] = text
    return out


#: the help of ``--bodies`` (inspect and preprocess)
BODIES_HELP = (
    "A rigid body fitted to named markers (C3D, Qualisys 3D TSV), for files whose markers have "
    "no 'Subject:' prefix; repeat for several bodies."
)
