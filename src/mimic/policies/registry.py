"""Architecture registry: a policy architecture is one module that registers itself.

A new architecture is a module in this package (or anywhere, imported before use) that subclasses
:class:`PolicyNet` and decorates the class with :func:`register`. The class owns what is
particular to it: its network (``forward``, ``step``), its settings (``Config``, a
:class:`~mimic.config.StrictModel` whose fields are ``TrainConfig.arch`` and are stored in
run.json ``hyperparameters.arch``), its training loss (``loss``; default: Huber on the
standardized pose outputs + BCE on the release logit) and its one-step sampling
(``next_features``: network outputs -> the next feature vector; default: decode the pose,
renormalize the quaternion into the previous one's hemisphere, feed back sigmoid(logit)). The
modules of this package are discovered automatically (``discover_builtin``), so adding
``mimic/policies/foo.py`` with a registered class is all it takes for ``mimic train --model foo``
to work.

Every network maps standardized inputs ``[B, T, F_in]`` to raw outputs ``[B, T, 8]``: seven
standardized pose values (position and quaternion, see ``normalization``) and one release logit.
"""

from __future__ import annotations

import importlib
import pkgutil
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, ClassVar, TypeVar

import torch
import torch.nn.functional as F
from pydantic import ValidationError
from torch import nn

from mimic.config import StrictModel, describe_errors
from mimic.errors import ConfigError
from mimic.features import QUAT, TARGET

if TYPE_CHECKING:
    from mimic.policies.data import Batchable
    from mimic.policies.normalization import TorchNormalization

#: Network outputs: seven standardized pose values, then the release logit.
N_OUTPUTS = 8

State = Any  # None (feed-forward), a tensor (GRU) or a tuple of tensors (LSTM)


class NoSettings(StrictModel):
    """An architecture without settings of its own."""


@dataclass(frozen=True)
class StepContext:
    """What a policy's loss and sampling may need besides the network's outputs: the run's
    normalization (float32 tensors) and the step (s, 1 / the dataset's rate)."""

    norm: TorchNormalization
    dt: float


class PolicyNet(nn.Module):
    """Base class of every policy network.

    Subclasses implement ``forward`` over whole sequences (teacher forcing) and ``step`` for one
    step with the state carried; ``recurrent`` says whether the network has memory (then it is
    trained on whole demonstrations, else on shuffled state transitions). ``Config`` declares
    the architecture's own settings; ``loss`` and ``next_features`` may be overridden (see the
    module doc).
    """

    recurrent: bool = False
    Config: ClassVar[type[StrictModel]] = NoSettings

    def __init__(self, n_inputs: int, hidden: int, config: StrictModel | None = None) -> None:
        super().__init__()
        self.n_inputs = n_inputs
        self.hidden = hidden
        self.config = config if config is not None else type(self).Config()

    def loss(
        self,
        y: torch.Tensor,
        batch: Batchable,
        huber_delta: float,
        release_weight: float,
        ctx: StepContext | None = None,
    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """Masked mean loss (total, pose part, release part) of outputs ``y`` [..., 8] against
        ``batch``: Huber (``huber_delta``) on the seven standardized pose outputs plus
        ``release_weight`` x BCE-with-logits of the release logit against the next g."""
        pose = F.huber_loss(y[..., :7], batch.pose, reduction="none", delta=huber_delta).mean(-1)
        return masked_total(pose, y, batch, release_weight)

    def next_features(self, x: torch.Tensor, y: torch.Tensor, ctx: StepContext) -> torch.Tensor:
        """One-step sampling: the next feature vectors [B, 12] from the current ones ``x`` and
        the outputs ``y`` [B, 8] (time + dt, decoded pose, unit quaternion in the previous
        one's hemisphere, release probability sigmoid(logit), target carried)."""
        return assemble_next(x, ctx.norm.decode_pose(x, y[:, :7]), y, ctx.dt)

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


def masked_total(
    pose: torch.Tensor, y: torch.Tensor, batch: Batchable, release_weight: float
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """(total, pose, release) means over the real steps of ``batch`` of a per-step pose loss
    ``pose`` [...] and the release BCE of the logits ``y[..., 7]``."""
    release = F.binary_cross_entropy_with_logits(y[..., 7], batch.release, reduction="none")
    count = batch.mask.sum().clamp_min(1.0)
    pose_l = (pose * batch.mask).sum() / count
    rel_l = (release * batch.mask).sum() / count
    return pose_l + release_weight * rel_l, pose_l, rel_l


def assemble_next(x: torch.Tensor, pose: torch.Tensor, y: torch.Tensor, dt: float) -> torch.Tensor:
    """Next feature vectors from the current ``x`` [B, 12], a raw next pose [B, 7] and the
    outputs ``y`` (release logit in column 7): the quaternion renormalized and flipped into the
    hemisphere of the previous one, time + dt, the target carried."""
    q = pose[:, 3:7]
    q = q / torch.linalg.vector_norm(q, dim=1, keepdim=True).clamp_min(1e-12)
    flip = (q * x[:, QUAT]).sum(dim=1, keepdim=True) < 0
    q = torch.where(flip, -q, q)
    return torch.cat([x[:, :1] + dt, pose[:, :3], q, torch.sigmoid(y[:, 7:8]), x[:, TARGET]], dim=1)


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

    def settings(self, values: dict[str, Any] | None = None) -> StrictModel:
        """The architecture's settings (``cls.Config``) from ``values``; ConfigError naming the
        bad ones."""
        try:
            return self.cls.Config(**(values or {}))
        except ValidationError as exc:
            raise ConfigError(
                f"invalid {self.name} settings (arch): {describe_errors(exc)}"
            ) from None

    def build(
        self, n_inputs: int, hidden: int, settings: dict[str, Any] | None = None
    ) -> PolicyNet:
        return self.cls(n_inputs, hidden, self.settings(settings))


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
    {
        "registry",
        "config",
        "progress",
        "normalization",
        "data",
        "training",
        "checkpoint",
        "device",
        "rollout",
        "fastpath",
        "flight_torch",
        "physics_loss",
    }
)


#: whether :func:`discover_builtin` ran (an architecture module imported on its own, e.g. the
#: velocity GRU importing the GRU, registers only itself and its imports)
_DISCOVERED: list[bool] = []


def discover_builtin() -> None:
    """Import every architecture module of ``mimic.policies`` so that it registers itself."""
    _DISCOVERED.append(True)
    package = __name__.rpartition(".")[0]  # by name: importing the package here is a circle
    for mod in pkgutil.iter_modules([str(Path(__file__).parent)]):
        if mod.name not in _INFRASTRUCTURE and not mod.name.startswith("_"):
            importlib.import_module(f"{package}.{mod.name}")


def get_architecture(name: str) -> Architecture:
    """The registered architecture ``name``; ConfigError listing the known ones otherwise."""
    if not _DISCOVERED:
        discover_builtin()
    try:
        return ARCHITECTURES[name]
    except KeyError:
        known = ", ".join(sorted(ARCHITECTURES)) or "none"
        raise ConfigError(f"unknown model architecture {name!r} (known: {known})") from None
