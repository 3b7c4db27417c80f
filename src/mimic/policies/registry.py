"""Architecture registry: a policy architecture is one module that registers itself.

A new architecture is a module in this package (or anywhere, imported before use) that subclasses
:class:`PolicyNet` and decorates the class with :func:`register`. The modules of this package are
discovered automatically (``discover_builtin``), so adding ``mimic/policies/foo.py`` with a
registered class is all it takes for ``mimic train --model foo`` to work.

Every network maps standardized inputs ``[B, T, F_in]`` to raw outputs ``[B, T, 8]``: seven
standardized pose values (position and quaternion, see ``normalization``) and one release logit.
"""

from __future__ import annotations

import importlib
import pkgutil
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, TypeVar

import torch
from torch import nn

from mimic.errors import ConfigError

#: Network outputs: seven standardized pose values, then the release logit.
N_OUTPUTS = 8

State = Any  # None (feed-forward), a tensor (GRU) or a tuple of tensors (LSTM)


class PolicyNet(nn.Module):
    """Base class of every policy network.

    Subclasses implement ``forward`` over whole sequences (teacher forcing) and ``step`` for one
    step with the state carried; ``recurrent`` says whether the network has memory (then it is
    trained on whole demonstrations, else on shuffled state transitions).
    """

    recurrent: bool = False

    def __init__(self, n_inputs: int, hidden: int) -> None:
        super().__init__()
        self.n_inputs = n_inputs
        self.hidden = hidden

    def initial_state(self, batch: int, device: torch.device | str = "cpu") -> State:
        """The state before the first step (None for feed-forward networks)."""
        return None

    def forward(self, x: torch.Tensor, state: State = None) -> tuple[torch.Tensor, State]:
        """Outputs ``[B, T, 8]`` for inputs ``[B, T, F_in]`` starting from ``state``."""
        raise NotImplementedError

    def step(self, x: torch.Tensor, state: State) -> tuple[torch.Tensor, State]:
        """One step: inputs ``[B, F_in]`` -> outputs ``[B, 8]`` and the next state."""
        y, state = self.forward(x[:, None, :], state)
        return y[:, 0, :], state


@dataclass(frozen=True)
class Architecture:
    """A registered architecture and its training defaults (paper Table 1)."""

    name: str
    cls: type[PolicyNet]
    default_lr: float
    default_batch_size: int
    description: str

    @property
    def recurrent(self) -> bool:
        return self.cls.recurrent

    def build(self, n_inputs: int, hidden: int) -> PolicyNet:
        return self.cls(n_inputs, hidden)


#: name -> Architecture, filled by :func:`register` (see ``discover_builtin``).
ARCHITECTURES: dict[str, Architecture] = {}

N = TypeVar("N", bound=type[PolicyNet])


def register(
    name: str, *, default_lr: float, default_batch_size: int, description: str = ""
) -> Callable[[N], N]:
    """Class decorator adding a :class:`PolicyNet` subclass to ``ARCHITECTURES`` as ``name``."""

    def deco(cls: N) -> N:
        if not (isinstance(cls, type) and issubclass(cls, PolicyNet)):
            raise TypeError(f"{cls!r} is not a PolicyNet subclass")
        known = ARCHITECTURES.get(name)
        if known is not None and known.cls.__qualname__ != cls.__qualname__:
            raise ValueError(f"architecture {name!r} is already registered by {known.cls}")
        doc = description or (cls.__doc__ or "").strip().splitlines()[0]
        ARCHITECTURES[name] = Architecture(name, cls, default_lr, default_batch_size, doc)
        return cls

    return deco


#: Modules of this package that are infrastructure, not architectures.
_INFRASTRUCTURE = frozenset(
    {"registry", "normalization", "data", "training", "checkpoint", "rollout", "fastpath"}
)


def discover_builtin() -> None:
    """Import every architecture module of ``mimic.policies`` so that it registers itself."""
    import mimic.policies as pkg

    for mod in pkgutil.iter_modules(pkg.__path__):
        if mod.name not in _INFRASTRUCTURE and not mod.name.startswith("_"):
            importlib.import_module(f"{pkg.__name__}.{mod.name}")


def get_architecture(name: str) -> Architecture:
    """The registered architecture ``name``; ConfigError listing the known ones otherwise."""
    if not ARCHITECTURES:
        discover_builtin()
    try:
        return ARCHITECTURES[name]
    except KeyError:
        known = ", ".join(sorted(ARCHITECTURES)) or "none"
        raise ConfigError(f"unknown model architecture {name!r} (known: {known})") from None
