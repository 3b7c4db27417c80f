"""The catalogue's shared inputs, made once for all of this folder's files (package scope: every
case reads them, none may change them, ``check_case`` checks that against the snapshot)."""

from __future__ import annotations

import pytest

from tests.cli.bad_inputs.catalogue import World, _snapshot, build_world


@pytest.fixture(scope="package")
def world(tmp_path_factory: pytest.TempPathFactory) -> World:
    """The shared inputs (see ``World``), in a temporary folder of their own."""
    return build_world(tmp_path_factory.mktemp("world"))


@pytest.fixture(scope="package")
def world_snapshot(world: World) -> dict[str, str]:
    """sha256 of every shared input before the first case: each case must leave them so."""
    return _snapshot(world.root)
