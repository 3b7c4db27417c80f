"""Command-line options generated from a pydantic config model, so that a setting is declared
once: as a field (name, type, default, bounds and a description with its unit).

:func:`model_options` decorates a Typer command whose function takes ``**settings``: each field of
the model (and of its nested models, e.g. ``[geometry]``) becomes one option, and
:func:`given_settings` turns the options given on the command line into the
``(top-level keys, {section: keys})`` that :func:`mimic.config.override` lays over a config file.
An option left alone sets nothing, so the file's value (or the model's default) stands.

A field says how its option looks through ``json_schema_extra``:

- ``"cli"``: its flags (``"--aborted"`` or ``["--demos", "-n"]``; default ``--field-name``);
- ``"metavar"``: how a tuple is written (``"LO:HI"``, ``"X,Y,Z"``).

Types: ``bool`` is a flag (``--name``; ``--no-name`` when the default is true), ``int``, ``float``
and ``str`` are typed options (``ge``/``le`` bounds as a click range), a tuple of numbers (or a
number-or-tuple union) is one argument of numbers separated by ``,`` or ``:``. Fields of other
types (tables, lists) are config-file only.
"""

from __future__ import annotations

import inspect
import re
import types
import typing
from collections.abc import Callable, Collection, Iterator, Mapping, Sequence
from dataclasses import dataclass
from typing import Any, TypeVar

import annotated_types
import typer
from pydantic import BaseModel
from pydantic.fields import FieldInfo

from mimic.errors import ConfigError

F = TypeVar("F", bound=Callable[..., Any])

#: the separator of a sequence of numbers given as one argument (``0.1:0.3``, ``2,1``)
_NUMBER_SEP = re.compile(r"[,:]")


@dataclass(frozen=True)
class ModelOption:
    """One generated option: the model key it sets (``section.key`` in a nested model), the
    Python parameter name Typer passes, its flags, and how its text becomes the key's value."""

    key: str
    param: str
    flags: tuple[str, ...]
    kind: type  # bool, int, float, str: what Typer parses; tuple: numbers parsed here
    lengths: tuple[int, ...] = ()  # tuple fields: the accepted counts (1 = a single number)
    metavar: str | None = None

    def value(self, raw: Any) -> Any:
        """The key's value of the option's raw value (ConfigError on malformed numbers)."""
        if self.kind is not tuple:
            return raw
        parts = [p.strip() for p in _NUMBER_SEP.split(str(raw))]
        try:
            numbers = tuple(float(p) for p in parts)
        except ValueError:
            numbers = ()
        if len(numbers) not in self.lengths:
            form = self.metavar or ",".join(["N"] * max(self.lengths))
            raise ConfigError(f"{self.flags[0]} takes {form}, got {raw!r}")
        return numbers[0] if len(numbers) == 1 else numbers


def _extra(field: FieldInfo) -> dict[str, Any]:
    extra = field.json_schema_extra
    return extra if isinstance(extra, dict) else {}


def _bounds(field: FieldInfo) -> dict[str, Any]:
    """The field's ``ge``/``le`` as click range keywords (``min``, ``max``)."""
    out: dict[str, Any] = {}
    for meta in field.metadata:
        if isinstance(meta, annotated_types.Ge):
            out["min"] = meta.ge
        elif isinstance(meta, annotated_types.Le):
            out["max"] = meta.le
    return out


def _tuple_lengths(annotation: Any) -> tuple[int, ...]:
    """Counts of numbers a tuple-valued annotation takes (``float | tuple[float, float]``:
    (1, 2)); empty when it holds no tuple of numbers."""
    args = typing.get_args(annotation)
    if typing.get_origin(annotation) is tuple:
        return (len(args),) if args and all(a in (int, float) for a in args) else ()
    if typing.get_origin(annotation) in (typing.Union, types.UnionType):
        lengths: list[int] = []
        for arg in args:
            if arg in (int, float):
                lengths.append(1)
            elif arg is not type(None):
                lengths += _tuple_lengths(arg)
        if any(n > 1 for n in lengths):
            return tuple(sorted(set(lengths)))
    return ()


def _scalar(annotation: Any) -> type | None:
    """``bool``, ``int``, ``float`` or ``str`` of a field's type (``X | None`` too), else None."""
    args = [a for a in typing.get_args(annotation) if a is not type(None)]
    if typing.get_origin(annotation) in (typing.Union, types.UnionType) and len(args) == 1:
        annotation = args[0]
    if typing.get_origin(annotation) is typing.Literal:  # a choice of words: the model checks it
        words = typing.get_args(annotation)
        return str if all(isinstance(w, str) for w in words) else None
    return annotation if annotation in (bool, int, float, str) else None


def _nested(annotation: Any) -> type[BaseModel] | None:
    if inspect.isclass(annotation) and issubclass(annotation, BaseModel):
        return annotation
    return None


def model_option_list(
    model: type[BaseModel],
    prefix: str = "",
    *,
    only: Collection[str] | None = None,
    flags: Mapping[str, str | Sequence[str]] | None = None,
) -> Iterator[ModelOption]:
    """The options of every field of ``model`` and of its nested models, in field order.

    ``only``: the keys (``section.key`` in a nested model) a command exposes, when not all;
    ``flags``: a command's own flags for some keys (``{"residual": "--absolute"}``), written as
    they are shown (for a flag, the one that turns the field's default around)."""
    for name, field in model.model_fields.items():
        key = prefix + name
        sub = _nested(field.annotation)
        if sub is not None:
            yield from model_option_list(sub, f"{key}.", only=only, flags=flags)
            continue
        lengths = _tuple_lengths(field.annotation)
        kind = tuple if lengths else _scalar(field.annotation)
        if kind is None or (only is not None and key not in only):
            continue  # a table or a list: config-file only; or a key the command leaves out
        shown = _flags(name, field, kind, (flags or {}).get(key))
        metavar = _extra(field).get("metavar")
        yield ModelOption(key, key.replace(".", "__"), shown, kind, lengths, metavar)


def _flags(
    name: str, field: FieldInfo, kind: type, given: str | Sequence[str] | None
) -> tuple[str, ...]:
    """An option's flags as shown: ``given`` (a command's own), else the field's ``cli`` (or
    ``--field-name``), as ``--no-...`` for a flag whose default is true."""
    if given is not None:
        return (given,) if isinstance(given, str) else tuple(given)
    flags = _extra(field).get("cli", "--" + name.replace("_", "-"))
    flags = (flags,) if isinstance(flags, str) else tuple(flags)
    if kind is bool and field.get_default(call_default_factory=True):
        flags = tuple(f"--no-{f[2:]}" for f in flags)
    return flags


def _shown(value: Any) -> str:
    """A tuple default as it is written on the command line (``-0.06,0.32,0.4``)."""
    return ",".join(f"{v:g}" for v in value) if isinstance(value, tuple) else str(value)


def _parameter(option: ModelOption, field: FieldInfo, unset: bool = False) -> inspect.Parameter:
    """The Typer parameter (name, annotation, ``typer.Option``) of one generated option;
    ``unset``: shown without a default (the command decides what leaving it out means)."""
    default = None if unset else field.get_default(call_default_factory=True)
    help_text = field.description or ""
    settings: dict[str, Any] = {"help": help_text}
    if option.kind is bool:  # the flag turns the field's default around (given_settings)
        if default:
            settings["help"] = f"{help_text} This flag sets {option.key} = false.".strip()
        typer_option = typer.Option(False, *option.flags, **settings)
        return inspect.Parameter(
            option.param, inspect.Parameter.KEYWORD_ONLY, default=typer_option, annotation=bool
        )
    if option.kind is tuple:  # one argument of numbers; the default shown as it is written
        settings["metavar"] = option.metavar
        annotation: Any = str | None
        default = None if default is None else _shown(default)
    else:
        settings.update(_bounds(field))
        annotation = option.kind if default is not None else option.kind | None
    typer_option = typer.Option(default, *option.flags, **settings)
    return inspect.Parameter(
        option.param, inspect.Parameter.KEYWORD_ONLY, default=typer_option, annotation=annotation
    )


def _field(model: type[BaseModel], key: str) -> FieldInfo:
    *sections, leaf = key.split(".")
    for name in sections:
        model = typing.cast(type[BaseModel], model.model_fields[name].annotation)
    return model.model_fields[leaf]


def model_options(
    model: type[BaseModel],
    *,
    only: Collection[str] | None = None,
    flags: Mapping[str, str | Sequence[str]] | None = None,
    unset: Collection[str] = (),
) -> Callable[[F], F]:
    """Decorate a command function taking ``**settings``: Typer sees one option per field of
    ``model`` in place of ``**settings`` (after the context and the arguments, before the
    command's own options, e.g. ``--config``), and the function receives them in ``settings``.
    The function's signature and annotations are set in place (what Typer reads). Nested
    models are one level deep (``[geometry]``), as :func:`mimic.config.override` takes them.
    ``only`` and ``flags``: the keys a command exposes and its own flags for some of them
    (:func:`model_option_list`); ``unset``: keys shown without a default, where what leaving the
    option out means is the command's to say (``mimic plan --method``). Two options with the
    same flag (two fields, or a field and one of the command's own options) are a programming
    error, raised here (at import)."""
    options = list(model_option_list(model, only=only, flags=flags))
    missing = set(only or ()) - {o.key for o in options}
    if missing:
        raise ValueError(f"{model.__name__}: no option for {sorted(missing)}")
    seen: dict[str, str] = {}
    for opt in options:
        for flag in opt.flags:
            if flag in seen:
                raise ValueError(f"{model.__name__}: {opt.key} and {seen[flag]} both use {flag}")
            seen[flag] = opt.key

    def decorate(func: F) -> F:
        sig = inspect.signature(func)
        own = [p for p in sig.parameters.values() if p.kind is not inspect.Parameter.VAR_KEYWORD]
        generated = [_parameter(o, _field(model, o.key), o.key in unset) for o in options]
        names = {p.name for p in own} | {"return"}
        hints = {k: v for k, v in typing.get_type_hints(func).items() if k in names}
        # the generated options after the context and the arguments, before the command's own
        options_first = [p for p in own if not isinstance(p.default, typer.models.OptionInfo)]
        _check_own_flags(func, [p for p in own if p not in options_first], seen)
        rest = [p.replace(kind=p.KEYWORD_ONLY) for p in own if p not in options_first]
        # what Typer reads: the signature (inspect.signature honours __signature__) and the hints
        params = options_first + generated + rest
        func.__signature__ = sig.replace(parameters=params)  # type: ignore[attr-defined]
        func.__annotations__ = {**hints, **{p.name: p.annotation for p in generated}}
        return func

    return decorate


def _check_own_flags(
    func: Callable[..., Any], own: list[inspect.Parameter], seen: dict[str, str]
) -> None:
    """ValueError when one of the command's own options uses a generated option's flag."""
    for p in own:
        for flag in p.default.param_decls or ("--" + p.name.replace("_", "-"),):
            if flag in seen:
                raise ValueError(f"{func.__name__}: --{p.name} and {seen[flag]} both use {flag}")


def given_settings(
    ctx: typer.Context, model: type[BaseModel]
) -> tuple[dict[str, Any], dict[str, dict[str, Any]]]:
    """The keys the options given on the command line set: (top-level keys, {section: keys}),
    for :func:`mimic.config.override`. An option left at its default sets nothing."""
    top: dict[str, Any] = {}
    sections: dict[str, dict[str, Any]] = {}
    for opt in model_option_list(model):
        source = ctx.get_parameter_source(opt.param)
        if source is None or getattr(source, "name", "") in ("DEFAULT", "DEFAULT_MAP"):
            continue
        raw = ctx.params[opt.param]
        if raw is None:
            continue
        value = opt.value(raw)
        if opt.kind is bool:  # the flag given: the field's default turned around
            value = bool(raw) != bool(_field(model, opt.key).get_default())
        section, _, leaf = opt.key.rpartition(".")
        (sections.setdefault(section, {}) if section else top)[leaf] = value
    return top, sections
