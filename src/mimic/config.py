"""Loading TOML configs into pydantic models: every key optional with a default, unknown keys
are an error (a typo must never be silently ignored). Each stage defines its own models on top of
``StrictModel``; the registry of every stage's top-level model is
:func:`mimic.config_reference.config_models`, above the stages, so this base module imports none
of them."""

from __future__ import annotations

import os
import sys
import types
import typing
from collections.abc import Mapping
from pathlib import Path
from typing import Any, ClassVar, TypeVar

from pydantic import BaseModel, ConfigDict, ValidationError, model_validator

from mimic.errors import ConfigError, MimicError

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib


def _wants_tuple(annotation: Any) -> bool:
    """Does a field's type take a tuple (``tuple[...]``, or a union with one)?"""
    origin = typing.get_origin(annotation)
    if origin is tuple:
        return True
    if origin in (typing.Union, types.UnionType):
        return any(_wants_tuple(a) for a in typing.get_args(annotation))
    return False


class StrictModel(BaseModel):
    """Base of every config section: unknown keys are rejected, values validated on assignment,
    and types are strict: ``rate_hz = true`` or ``rate_hz = "100"`` is an error, never 1 Hz or
    100 Hz (an integer is still a float: ``rate_hz = 100``); NaN and infinities are refused (a NaN
    bound is never enforced). TOML arrays fill tuple fields. A key listed in ``renamed_keys``
    (old name -> new name) is refused with a message naming the new key."""

    model_config = ConfigDict(
        extra="forbid", validate_assignment=True, strict=True, allow_inf_nan=False
    )
    #: Keys renamed since an earlier release (old -> new): an old config file gets a clear error.
    renamed_keys: ClassVar[dict[str, str]] = {}

    @model_validator(mode="before")
    @classmethod
    def _arrays_as_tuples(cls, data: Any) -> Any:
        if isinstance(data, dict):
            old = [k for k in cls.renamed_keys if k in data]
            if old:
                raise ValueError(
                    "; ".join(f"key {k!r} was renamed to {cls.renamed_keys[k]!r}" for k in old)
                )
        # strict mode takes only tuples for tuple fields; TOML (and JSON) give lists
        if isinstance(data, dict):
            for name, field in cls.model_fields.items():
                key = field.alias or name
                if isinstance(data.get(key), list) and _wants_tuple(field.annotation):
                    data = {**data, key: tuple(data[key])}
        return data


M = TypeVar("M", bound=BaseModel)


def _model_in(annotation: Any) -> type[BaseModel] | None:
    """The pydantic model a field's type holds (``Sub``, ``Sub | None``, ``list[Sub]``), if any."""
    if isinstance(annotation, type) and issubclass(annotation, BaseModel):
        return annotation
    for arg in typing.get_args(annotation):
        found = _model_in(arg)
        if found is not None:
            return found
    return None


def _model_at(model: type[BaseModel], loc: tuple[Any, ...]) -> type[BaseModel] | None:
    """The model class of the table at ``loc`` (a pydantic error location) inside ``model``."""
    current: type[BaseModel] | None = model
    for part in loc:
        if current is None:
            return None
        if isinstance(part, int):  # an element of an array of tables: same model
            continue
        field = current.model_fields.get(str(part))
        if field is None:
            return None
        current = _model_in(field.annotation)
    return current


def unknown_key_message(model: type[BaseModel], loc: tuple[Any, ...]) -> str:
    """Why the key at ``loc`` is refused: the nearest valid key ("did you mean `datum_xy`?") and
    every valid key of its table, so a typo is fixed from the message alone."""
    import difflib

    parent = _model_at(model, loc[:-1])
    if parent is None:
        return "unknown key"
    valid = [f.alias or name for name, f in parent.model_fields.items()]
    table = ".".join(str(p) for p in loc[:-1] if not isinstance(p, int))
    where = f"[{table}]" if table else "the top level"
    near = difflib.get_close_matches(str(loc[-1]), valid, n=1, cutoff=0.6)
    hint = f" (did you mean `{near[0]}`?)" if near else ""
    return f"unknown key{hint}; the keys of {where} are: {', '.join(valid)}"


def _error_text(e: Any, model: type[BaseModel] | None) -> str:
    """One pydantic error as ``key: reason`` (an unknown key with its valid neighbours)."""
    key = ".".join(str(p) for p in e["loc"]) or "(top)"
    if e["type"] == "extra_forbidden" and model is not None:
        return f"{key}: {unknown_key_message(model, tuple(e['loc']))}"
    return f"{key}: {e['msg']}"


def load_toml_model(path: str | os.PathLike[str] | None, model: type[M]) -> M:
    """Read ``path`` (TOML) into ``model``; None gives the defaults. Errors name file and key."""
    if path is None:
        return model()
    path = Path(path)
    if path.is_dir():
        raise ConfigError(f"{path}: is a folder, not a config file")
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise ConfigError(f"{path}: no such config file") from None
    except UnicodeDecodeError:
        raise ConfigError(f"{path}: not a text (UTF-8 TOML) file") from None
    except OSError as exc:
        raise ConfigError(f"{path}: cannot be read ({exc.strerror or exc})") from None
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{path}: not valid TOML ({exc})") from None
    except RecursionError:
        raise ConfigError(f"{path}: nested too deeply to be a config file") from None
    try:
        return model.model_validate(data)
    except RecursionError:
        raise ConfigError(f"{path}: nested too deeply to be a config file") from None
    except ValidationError as exc:
        problems = "; ".join(_error_text(e, model) for e in exc.errors())
        raise ConfigError(f"{path}: {problems}") from None
    except MimicError as exc:  # a validator's own check of a user's value
        raise ConfigError(f"{path}: {exc}") from None


def override(
    model: M,
    values: Mapping[str, Any],
    sections: Mapping[str, Mapping[str, Any]] | None = None,
) -> M:
    """``model`` with the keys of ``values`` (and of each nested section in ``sections``, e.g.
    ``{"geometry": {...}}``) replaced, validated as a whole: command-line options over a config
    file. Keys set before stay set (``model_fields_set``); a bad value is a ConfigError naming
    the key and the value."""
    data: dict[str, Any] = {k: getattr(model, k) for k in model.model_fields_set}
    for name, changes in (sections or {}).items():
        if changes:
            sub = getattr(model, name)
            data[name] = {**{k: getattr(sub, k) for k in sub.model_fields_set}, **changes}
    data.update(values)
    try:
        return type(model).model_validate(data)
    except ValidationError as exc:
        raise ConfigError(describe_errors(exc, type(model))) from None


def describe_errors(exc: ValidationError, model: type[BaseModel] | None = None) -> str:
    """A pydantic validation error as one line naming each key, the value given and why (an
    unknown key of ``model`` with the nearest valid key and the keys of its table)."""
    parts = []
    for e in exc.errors():
        key = ".".join(str(p) for p in e["loc"]) or "(top)"
        if e["type"] == "extra_forbidden" and model is not None:
            parts.append(f"{key}: {unknown_key_message(model, tuple(e['loc']))}")
            continue
        given = f" = {e['input']!r}" if e["type"] != "missing" and e["loc"] else ""
        parts.append(f"{key}{given}: {e['msg']}")
    return "; ".join(parts)
