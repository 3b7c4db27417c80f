"""The catalogue as a whole: every ``mimic`` command has cases (gathered from all the
``test_<command>.py`` files here), and case ids are unique across the files."""

from __future__ import annotations

import typer.main

from mimic.cli import app
from tests.cli.bad_inputs.catalogue import all_cases


def test_catalogue_covers_every_command() -> None:
    from collections import Counter

    cases = all_cases()
    counts = Counter(c.cmd for c in cases)
    commands = set(typer.main.get_command(app).commands)  # type: ignore[attr-defined]
    assert set(counts) == commands, commands - set(counts)
    assert len(cases) >= 80
    assert len({c.id for c in cases}) == len(cases)
