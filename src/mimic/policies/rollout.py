"""Autoregressive rollout of a trained policy (paper Section 5.3, Eq. 16).

Each step the network sees the current feature vector and predicts the next pose and the release
logit; the next feature vector is then built as

* time signal: previous + 1/100 s (kept in column 0 even when the model ignores it),
* position: predicted (residual models: current + predicted change),
* quaternion: predicted, renormalized to unit length and flipped into the hemisphere of the
  previous one (q and -q are the same rotation; a flip would poison the next input),
* g: the predicted release probability sigmoid(logit),
* target: carried unchanged.

A recurrent policy carries its hidden state from step to step, so a rollout of T steps costs T
cell updates; :meth:`Policy.rollout_full_history` is the quadratic reference that re-runs the
network over the whole history at every step, as the authors' code does. Batches of initial
vectors (one per target) run together.
"""

from __future__ import annotations

import copy
import os
from typing import Any

import numpy as np
import torch
from numpy.typing import ArrayLike

from mimic.errors import InputError, MimicError
from mimic.features import FEATURES, QUAT, RATE_HZ, TARGET
from mimic.plan import CartesianPlan, plan_from_features
from mimic.policies.checkpoint import load_checkpoint
from mimic.policies.device import BF16_MIN_BATCH, bf16_matmul_available, pick_device
from mimic.policies.normalization import Normalization
from mimic.policies.records import RunInfo
from mimic.policies.registry import PolicyNet, State, StepContext

N_FEATURES = len(FEATURES)


class Policy:
    """A trained policy ready to generate trajectories (see the module docstring).

    Attributes: ``info`` (the run.json dict), ``time_signal`` (whether the model uses column t),
    ``architecture`` (registry name), ``recurrent``, ``device``, ``net`` and ``normalization``.
    """

    def __init__(
        self,
        net: PolicyNet,
        info: RunInfo,
        normalization: Normalization,
        device: torch.device | str = "cpu",
    ) -> None:
        self.device = torch.device(device)
        self.net = net.to(self.device).eval()
        self.info = info
        self.normalization = normalization
        self.time_signal = normalization.time_signal
        self.architecture = str(info.get("architecture", type(net).__name__))
        self._norm = normalization.torch(self.device)
        #: step of the time signal (s): 1 / the training dataset's rate (run.json ``rate_hz``)
        self.dt = 1.0 / float(info.get("rate_hz", RATE_HZ))
        self._ctx = StepContext(self._norm, self.dt)
        self._kernel: Any = None  # NumPy kernel, folded from the weights on first use
        self._kernel_ready = False
        self._net_bf16: PolicyNet | None = None  # bf16 copy of the weights (precision bf16)
        #: "fp32", or "bf16": the network's matrix products in bfloat16 (AMX / AVX-512 BF16
        #: units), inputs, state and outputs kept in fp32 between steps (see set_precision)
        self.precision = "fp32"
        self._bf16_now = False  # whether the running rollout uses the bf16 weights
        self._drift_checked = False  # "auto": the bf16 drift check ran (see set_precision)

    @property
    def recurrent(self) -> bool:
        return self.net.recurrent

    def __repr__(self) -> str:
        hidden = self.info.get("hyperparameters", {}).get("hidden", "?")
        return (
            f"Policy({self.architecture}, hidden={hidden}, time_signal={self.time_signal}, "
            f"dataset={self.info.get('dataset_id')})"
        )

    # --- public API ---------------------------------------------------------------------------
    def set_precision(self, precision: str = "auto") -> str:
        """Choose the precision of the network's products: "fp32", "bf16" or "auto".

        bf16 runs the layers on a bfloat16 copy of the weights (about 2x faster at batch 1000
        on CPUs with bf16 matrix units) while the pose, quaternion, release feedback and the
        carried hidden state stay fp32, so rounding does not accumulate through the feedback.
        "auto" (``load``'s default) is possible only where the device has bf16 matrix units
        (else fp32); it uses bf16 for rollouts of at least ``BF16_MIN_BATCH`` trajectories and
        fp32 (the NumPy kernel) for smaller ones, where bf16's casts cost more than its products
        save. Before its first bf16 rollout it checks that a rollout of the training targets
        stays within ``BF16_DRIFT_M`` of the fp32 one, and falls back to fp32 for good if not
        (checked then, not here: a policy that only ever plans one throw never pays for it).
        Returns the choice ("fp32", "bf16" or "auto").
        """
        if precision not in ("fp32", "bf16", "auto"):
            raise InputError(f"precision must be fp32, bf16 or auto, not {precision!r}")
        if precision != "fp32" and self._net_bf16 is None:
            self._net_bf16 = copy.deepcopy(self.net).to(torch.bfloat16).eval()
        if precision == "auto" and not bf16_matmul_available(self.device):
            precision = "fp32"
        self.precision = precision
        self._bf16_now = precision == "bf16"
        self._drift_checked = False
        return precision

    def _wants_bf16(self, batch: int) -> bool:
        """Whether a rollout or step of ``batch`` trajectories runs bf16 (see set_precision)."""
        if self.precision == "bf16":
            return True
        if self.precision != "auto" or batch < BF16_MIN_BATCH:
            return False
        if not self._drift_checked:
            self._drift_checked = True
            if bf16_drift(self) > BF16_DRIFT_M:
                self.precision = "fp32"
                return False
        return True

    def initial_state(self, batch: int) -> State:
        """The network state before the first step of ``batch`` trajectories."""
        return self.net.initial_state(batch, self.device)

    def step(self, features: np.ndarray, state: State = None) -> tuple[np.ndarray, State]:
        """One closed-loop step: features ``[B, 12]`` -> (next features ``[B, 12]``, state).

        The caller may replace the pose of the returned features by an observed one before the
        next call. ``state=None`` means the initial state.
        """
        x = self._as_tensor(features)
        if state is None:
            state = self.initial_state(x.shape[0])
        self._bf16_now = self._wants_bf16(x.shape[0])
        with torch.inference_mode():
            nxt, state = self._advance(x, state)
        out = nxt.to("cpu", torch.float64).numpy()
        f = np.atleast_2d(np.asarray(features, dtype=np.float64))
        out[:, 0] = f[:, 0] + self.dt  # carried columns exactly, not through float32
        out[:, TARGET] = f[:, TARGET]
        return (out[0] if np.ndim(features) == 1 else out), state

    def rollout(self, initial: np.ndarray, steps: int, *, engine: str = "auto") -> np.ndarray:
        """Generate ``steps`` steps from initial vectors ``[B, 12]`` -> ``[B, steps + 1, 12]``.

        Row 0 is the initial vector (time signal 0, start pose, g = 0, target). The state is
        carried step to step (linear cost). ``engine``: "torch" runs the network step by step
        on its device (nothing leaves it until the end); "numpy" uses the folded NumPy kernel of
        ``fastpath`` (MLP and GRU on CPU: 4-5x faster at batch 1, as fast at batch 1000);
        "auto" picks NumPy when the policy is on the CPU and has a kernel, else torch.
        """
        x = self._as_tensor(initial)
        steps = _check_steps(steps, x.shape[0])
        if engine not in ("auto", "torch", "numpy"):
            raise ValueError(f"engine must be auto, torch or numpy, not {engine!r}")
        if self.precision == "bf16" and engine == "numpy":
            raise ValueError("the NumPy kernel has no bf16: use engine torch or auto")
        self._bf16_now = engine != "numpy" and self._wants_bf16(x.shape[0])
        use_numpy = engine != "torch" and not self._bf16_now
        kernel = self._numpy_kernel() if use_numpy else None
        if engine == "numpy" and kernel is None:
            raise ValueError(f"no NumPy kernel for a {self.architecture} policy on {self.device}")
        if kernel is not None:
            out = kernel.rollout(x.cpu().numpy(), steps).astype(np.float64)
            return _exact_carried(out, initial, self.dt)
        with torch.inference_mode():
            traj = torch.empty(x.shape[0], steps + 1, N_FEATURES, device=self.device)
            traj[:, 0] = x
            state = self.initial_state(x.shape[0])
            for i in range(steps):
                x, state = self._advance(x, state)
                traj[:, i + 1] = x
        return _exact_carried(traj.to("cpu", torch.float64).numpy(), initial, self.dt)

    def rollout_full_history(self, initial: np.ndarray, steps: int) -> np.ndarray:
        """Reference rollout re-running the network over the whole history at every step.

        Quadratic in ``steps`` (what the authors' code does); gives the same trajectory as
        :meth:`rollout` to float tolerance. Used by the tests and the benchmark.
        """
        x = self._as_tensor(initial)
        steps = _check_steps(steps, x.shape[0])
        with torch.inference_mode():
            traj = torch.empty(x.shape[0], steps + 1, N_FEATURES, device=self.device)
            traj[:, 0] = x
            for i in range(steps):
                hist = self._norm.inputs(traj[:, : i + 1])
                y, _ = self.net(hist, self.initial_state(x.shape[0]))
                traj[:, i + 1] = self._next_features(traj[:, i], y[:, -1])
        return _exact_carried(traj.to("cpu", torch.float64).numpy(), initial, self.dt)

    def initial_features(
        self, targets: ArrayLike, start_orientation: ArrayLike | None = None
    ) -> np.ndarray:
        """Initial vectors ``[B, 12]`` for targets ``[B, 3]`` (or ``[3]``) relative to the start.

        Time signal 0, position 0 (the plan is relative to the motion start), the given start
        orientation (default: the mean start orientation of the training demonstrations, from
        run.json), g = 0 and the target. The start quaternion is normalized and put into the
        hemisphere of the training starts (q and -q are the same rotation, but the network only
        saw one of them).
        """
        tgt = np.atleast_2d(np.asarray(targets, dtype=np.float64))
        if tgt.shape[1] != 3:
            raise InputError(f"targets must have shape [B, 3], got {np.shape(targets)}")
        if not np.isfinite(tgt).all():
            raise InputError(f"target must be finite numbers x y z, got {tgt[0].tolist()}")
        reference = np.asarray(self.info["rollout_defaults"]["start_orientation"], dtype=float)
        q = reference if start_orientation is None else np.asarray(start_orientation, dtype=float)
        norm = np.linalg.norm(q)
        if q.shape != (4,) or not np.isfinite(q).all() or norm < 1e-9:
            raise InputError(f"start orientation must be a quaternion qx qy qz qw, got {q}")
        q = q / norm
        if q @ reference < 0:
            q = -q
        init = np.zeros((len(tgt), N_FEATURES))
        init[:, QUAT] = q
        init[:, TARGET] = tgt
        return init

    def plan(
        self,
        target: ArrayLike,
        start_orientation: ArrayLike | None = None,
        steps: int | None = None,
    ) -> CartesianPlan:
        """Roll out one target (relative to the start) into a Cartesian plan.

        ``steps`` defaults to the longest training demonstration (run.json ``rollout_defaults``).
        """
        if steps is None:
            steps = int(self.info["rollout_defaults"]["steps"])
        traj = self.rollout(self.initial_features(target, start_orientation), steps)
        return plan_from_features(traj[0], dt=self.dt)

    # --- internals ----------------------------------------------------------------------------
    def _numpy_kernel(self) -> Any:
        """The folded NumPy kernel (built once, on first use); None if there is none."""
        if self.device.type != "cpu":
            return None
        if not self._kernel_ready:
            from mimic.policies.fastpath import numpy_kernel

            self._kernel = numpy_kernel(self.net, self.normalization, self.dt)
            self._kernel_ready = True
        return self._kernel

    def _advance(self, x: torch.Tensor, state: State) -> tuple[torch.Tensor, State]:
        if self._bf16_now and self._net_bf16 is not None:
            y, state = self._net_bf16.step(
                self._norm.inputs(x).to(torch.bfloat16), _cast_state(state, torch.bfloat16)
            )
            return self._next_features(x, y.float()), _cast_state(state, torch.float32)
        y, state = self.net.step(self._norm.inputs(x), state)
        return self._next_features(x, y), state

    def _next_features(self, x: torch.Tensor, y: torch.Tensor) -> torch.Tensor:
        """Next feature vectors [B, 12] from current ones and network outputs [B, 8]: the
        network's own one-step sampling (``PolicyNet.next_features``)."""
        return self.net.next_features(x, y, self._ctx)

    def _as_tensor(self, features: np.ndarray) -> torch.Tensor:
        f = np.asarray(features, dtype=np.float64)
        if f.ndim == 1:
            f = f[None, :]
        if f.ndim != 2 or f.shape[1] != N_FEATURES or f.shape[0] < 1:
            raise InputError(
                f"features must have shape [B, {N_FEATURES}] ({', '.join(FEATURES)}), "
                f"got {np.shape(features)}"
            )
        if not np.isfinite(f).all():
            raise InputError("features contain NaN or infinite values")
        return torch.tensor(f, dtype=torch.float32, device=self.device)


def _exact_carried(out: np.ndarray, initial: np.ndarray, dt: float) -> np.ndarray:
    """Set row 0, the time signal and the target of a float32 rollout exactly (float64)."""
    init = np.atleast_2d(np.asarray(initial, dtype=np.float64))
    out[:, 0] = init
    out[:, :, 0] = init[:, :1] + np.arange(out.shape[1]) * dt
    out[:, :, 9:12] = init[:, None, 9:12]
    return out[0] if np.ndim(initial) == 1 else out


#: "auto" keeps fp32 when bf16 moves a 150-step rollout's position further than this (m).
BF16_DRIFT_M = 0.01


def bf16_drift(policy: Policy, steps: int | None = None, batch: int = 8) -> float:
    """Largest position difference (m) between bf16 and fp32 rollouts of ``batch`` targets
    spread over the training range (run.json ``rollout_defaults``), over ``steps`` steps
    (default: the longest training demonstration)."""
    d = policy.info.get("rollout_defaults", {})
    lo = np.asarray(d.get("target_min", [-1.5, -0.3, -1.0]), dtype=np.float64)
    hi = np.asarray(d.get("target_max", lo), dtype=np.float64)
    targets = lo + (hi - lo) * np.linspace(0.0, 1.0, batch)[:, None]
    steps = int(steps or d.get("steps", 150))
    init = policy.initial_features(targets)
    saved = policy.precision
    try:
        policy.precision = "fp32"
        ref = policy.rollout(init, steps, engine="torch")
        if policy._net_bf16 is None:
            policy._net_bf16 = copy.deepcopy(policy.net).to(torch.bfloat16).eval()
        policy.precision = "bf16"
        low = policy.rollout(init, steps, engine="torch")
    finally:
        policy.precision = saved
    return float(np.max(np.linalg.norm(low[:, :, 1:4] - ref[:, :, 1:4], axis=-1)))


def _cast_state(state: State, dtype: torch.dtype) -> State:
    """The recurrent state (a tensor, a tuple of tensors or None) in ``dtype``."""
    if state is None:
        return None
    if isinstance(state, tuple):
        return tuple(s.to(dtype) for s in state)
    return state.to(dtype)


#: Longest rollout (steps): 1000 s at 100 Hz, minutes more than any throw; bounded before the
#: trajectory array is allocated (1e8 steps would be ~10 GB per rollout).
MAX_STEPS = 100_000
#: Most feature values one batched rollout may hold (B x (steps + 1) x 12 float64: 2.4 GB).
MAX_ROLLOUT_VALUES = 300_000_000


def _check_steps(steps: int, batch: int = 1) -> int:
    if int(steps) != steps or not 0 <= steps <= MAX_STEPS:
        raise InputError(f"--steps / steps must be an integer from 0 to {MAX_STEPS}, got {steps!r}")
    if batch * (int(steps) + 1) * N_FEATURES > MAX_ROLLOUT_VALUES:
        raise InputError(
            f"a rollout of {batch} x {int(steps)} steps is too large (at most "
            f"{MAX_ROLLOUT_VALUES // N_FEATURES} values per feature): roll out in smaller batches"
        )
    return int(steps)


def target_excess(info: RunInfo, target: np.ndarray) -> float:
    """How far (m) ``target`` lies outside the box of the training targets (run.json
    ``rollout_defaults.target_min/max``); 0 inside, NaN when the run does not record it."""
    rd = info.get("rollout_defaults", {})
    if "target_min" not in rd or "target_max" not in rd:
        return float("nan")
    lo = np.asarray(rd["target_min"], dtype=float)
    hi = np.asarray(rd["target_max"], dtype=float)
    t = np.asarray(target, dtype=float)
    return float(np.linalg.norm(np.maximum(lo - t, 0.0) + np.maximum(t - hi, 0.0)))


#: A rollout target this far (m) outside the training targets' box is warned about; beyond
#: TARGET_REFUSE_M it is refused unless forced.
TARGET_WARN_M = 0.05
TARGET_REFUSE_M = 0.5


def check_target(
    policy: Policy, target: Any, source: object = "", force: bool = False
) -> str | None:
    """A warning when ``target`` lies more than TARGET_WARN_M outside the training targets' box
    (None inside it); MimicError beyond TARGET_REFUSE_M unless ``force``: the policy never saw
    such a throw. ``source`` (the run folder) starts the message."""
    t = np.asarray(target, dtype=float)
    excess = target_excess(policy.info, t)
    if not excess > TARGET_WARN_M:
        return None
    rd = policy.info["rollout_defaults"]
    box = " .. ".join(
        "(" + ", ".join(f"{v:+.2f}" for v in rd[k]) + ")" for k in ("target_min", "target_max")
    )
    what = (
        f"{source}: target ({', '.join(f'{v:g}' for v in t)}) is {excess:.3g} m outside "
        f"the training targets {box}: the policy never saw such a throw"
    )
    if excess > TARGET_REFUSE_M and not force:
        raise MimicError(f"{what} (pass --force to roll out anyway)")
    return what


def load(run_dir: str | os.PathLike[str], device: str = "cpu", precision: str = "auto") -> Policy:
    """Load a run folder written by :func:`mimic.policies.train` as a :class:`Policy`.

    ``device``: "cpu" (default: fastest for small batches), "cuda" or "auto"; ``precision``:
    "auto" (default: bf16 products for batches of 256 or more where the CPU or GPU has bf16
    matrix units and the drift check holds, else fp32), "fp32" or "bf16"
    (:meth:`Policy.set_precision`). Raises CheckpointError
    for a missing, corrupt or foreign checkpoint.
    """
    dev = pick_device(device)
    net, info, norm = load_checkpoint(run_dir, dev)
    policy = Policy(net, info, norm, dev)
    policy.set_precision(precision)
    return policy
