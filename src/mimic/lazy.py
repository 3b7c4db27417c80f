"""Package attributes loaded on first use (PEP 562), so that importing a package's settings (which
``mimic COMMAND --help`` does to build its options) does not load its heavy modules."""

from __future__ import annotations

import importlib
import sys
from collections.abc import Callable, Mapping
from typing import Any


def lazy_getattr(
    package: str,
    exports: Mapping[str, str],
    before: Callable[[str], None] | None = None,
) -> Callable[[str], Any]:
    """A module ``__getattr__`` for ``package``: each public name of ``exports`` (name -> the
    module that defines it) is imported on first use and kept as the package's attribute;
    ``before(name)``, if given, runs first (e.g. registering built-ins)."""

    def __getattr__(name: str) -> Any:
        module = exports.get(name)
        if module is None:
            raise AttributeError(f"module {package!r} has no attribute {name!r}")
        if before is not None:
            before(name)
        value = getattr(importlib.import_module(module), name)
        setattr(sys.modules[package], name, value)
        return value

    return __getattr__
