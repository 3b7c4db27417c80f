"""docs/config.md is generated from the config models (mimic.config_reference) and cannot drift:
the committed page must equal the generated one, every field must have a description, and every
default the page shows must be the TOML spelling of the model's real default."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path
from typing import Literal

import pytest
from pydantic import Field

from mimic.config import StrictModel, load_toml_model
from mimic.config_reference import (
    REGENERATE,
    config_models,
    fields_without_description,
    iter_keys,
    render,
    render_model,
)
from tests.conftest import REPO

PAGE = REPO / "docs" / "config.md"


def test_committed_reference_is_the_generated_one() -> None:
    committed = PAGE.read_text(encoding="utf-8") if PAGE.is_file() else ""
    assert committed == render(), (
        f"docs/config.md differs from the config models: regenerate it with `{REGENERATE}`"
    )


def test_every_config_field_has_a_description() -> None:
    missing = fields_without_description()
    assert not missing, (
        "config fields without a description (add Field(..., description='... (unit)')), then "
        f"`{REGENERATE}`:\n" + "\n".join(missing)
    )


def test_the_module_prints_the_page() -> None:
    out = subprocess.run(
        [sys.executable, "-m", "mimic.config_reference"], capture_output=True, check=True
    ).stdout.decode("utf-8")
    assert out == render()


@pytest.mark.parametrize("name", list(config_models()))
def test_the_shown_defaults_are_the_models_defaults(name: str, tmp_path: Path) -> None:
    """Write every key with the default the page shows into a TOML file: it must load, and load
    into exactly the model's defaults (so the page spells every default as TOML would)."""
    model = config_models()[name]
    lines, section = [], None
    for k in iter_keys(model):
        if k.default == "unset":
            continue
        table, _, key = k.key.rpartition(".")
        if table != section:
            lines.append(f"[{table}]" if table else "")
            section = table
        lines.append(f"{key} = {k.default}")
    path = tmp_path / f"{name}.toml"
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    assert load_toml_model(path, model) == model()
    assert list(iter_keys(model)), f"{name} has no keys"


class _Inner(StrictModel):
    """Inner section.

    Second paragraph not shown."""

    rate_hz: float = Field(100.0, ge=10, le=1000, description="Grid rate (Hz).")
    method: Literal["linear", "ffill"] = Field("linear", description="Interpolation | fill.")
    k: float | None = Field(None, gt=0, description="Drag k (1/m); unset: estimated.")
    plain: int = 3


class _Top(StrictModel):
    """A top-level model."""

    inner: _Inner = _Inner()
    pair: tuple[float, float] = Field((0.05, 0.05), description="Half-widths (m).")


def test_render_model_on_a_known_model() -> None:
    text = render_model("toy", _Top)
    assert text.startswith(f"## toy\n\n`{_Top.__module__}._Top`: A top-level model.\n")
    assert "- `[inner]`: Inner section." in text and "Second paragraph" not in text
    rows = [line for line in text.splitlines() if line.startswith("| `")]
    assert rows == [
        "| `inner.rate_hz` | float, 10 ≤ x ≤ 1000 | `100.0` | Grid rate (Hz). |",
        '| `inner.method` | "linear" \\| "ffill" | `"linear"` | Interpolation \\| fill. |',
        "| `inner.k` | float \\| unset, > 0 | `unset` | Drag k (1/m); unset: estimated. |",
        "| `inner.plain` | int | `3` |  |",
        "| `pair` | [float, float] | `[0.05, 0.05]` | Half-widths (m). |",
    ]
    assert [k.key for k in iter_keys(_Top) if not k.description] == ["inner.plain"]
