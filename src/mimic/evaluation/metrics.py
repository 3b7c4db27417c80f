"""Trajectory metrics of paper Section 5.5: global (Eq. 19) and stepwise (Eq. 20).

A demonstration ``Y`` and the policy's rollout ``Ŷ`` from the same initial state are compared on
the columns the policy *generates* (``mimic.features.OUTPUTS``: x, y, z, qx, qy, qz, qw, g). The
time signal and the target are copied from step to step by construction and would only inflate the
similarity, so they are left out. Row 0 is the shared initial state (identical by construction)
and is left out too: the comparison covers the generated steps 1..T-1 of each demonstration.

Everything here is pure NumPy on arrays ``[T, 12]`` in ``mimic.features.FEATURES`` order.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from mimic.features import FEATURES, OUTPUTS, POS, QUAT, RELEASE_THRESHOLD, G, released

#: Column indices (into FEATURES) of the generated outputs.
OUTPUT_COLUMNS = np.array([FEATURES.index(name) for name in OUTPUTS])
#: Probabilities are clipped to [EPS, 1 - EPS] before the logarithm of the cross-entropy.
EPS = 1e-7

#: Every metric of metrics.json, in its order (that of its columns and report tables), with its
#: unit as printed ("1": a ratio or share; "mixed": a distance over the generated columns, metres
#: and quaternion components together, as in the paper's Eq. 19-20). The one list of the keys:
#: METRIC_KEYS and STEPWISE_KEYS are read from it.
METRIC_UNITS: dict[str, str] = {
    "pearson": "1",
    "cosine": "1",
    "euclidean_global": "mixed",
    "manhattan_global": "mixed",
    "euclidean_mean": "mixed",
    "manhattan_mean": "mixed",
    "position_error": "m",
    "rotation_error": "rad",
    "release_error": "share of steps",
    "release_cross_entropy": "nats",
    "release_rate": "share of rollouts",
    "release_rate_plan": "share of rollouts",
    "throw_error": "m",
    "throw_error_released": "m",
    "throw_error_robust": "m",
    "target_miss": "m",
    "target_miss_released": "m",
    "target_miss_demo": "m",
}
#: The keys of metrics.json, in this order.
METRIC_KEYS: tuple[str, ...] = tuple(METRIC_UNITS)
#: Metrics that are infinite (null in JSON) when some rollout never releases or never lands.
INFINITE_WHEN_UNRELEASED: tuple[str, ...] = ("throw_error", "throw_error_robust", "target_miss")


def compared(seq: np.ndarray) -> np.ndarray:
    """The part of a trajectory ``[T, 12]`` that the metrics compare: steps 1.., output columns."""
    seq = np.asarray(seq, dtype=np.float64)
    return seq[1:, OUTPUT_COLUMNS]


def global_metrics(demos: Sequence[np.ndarray], rollouts: Sequence[np.ndarray]) -> dict[str, float]:
    """Global similarity over all demonstrations concatenated (paper Eq. 19).

    With ``y`` and ``ŷ`` the flattened concatenation of every compared element (all demos, all
    generated steps, all output columns), ``N`` their number of elements:

    - ``pearson``  = Σ(y - ȳ)(ŷ - ŷ̄) / sqrt(Σ(y - ȳ)² Σ(ŷ - ŷ̄)²)  (NaN when either is constant)
    - ``cosine``   = y·ŷ / (‖y‖₂ ‖ŷ‖₂)
    - ``euclidean_global`` = ‖y - ŷ‖₂ / N
    - ``manhattan_global`` = ‖y - ŷ‖₁ / N

    The distances are normalized by the number of elements, as the paper does, so datasets of
    different size are comparable.
    """
    y = np.concatenate([compared(d).ravel() for d in demos])
    yh = np.concatenate([compared(r).ravel() for r in rollouts])
    if y.shape != yh.shape:
        raise ValueError(f"demos and rollouts differ in size ({y.size} vs {yh.size} elements)")
    n = y.size
    if n == 0:
        nan = float("nan")
        return {
            "pearson": nan,
            "cosine": nan,
            "euclidean_global": nan,
            "manhattan_global": nan,
        }
    dy, dyh = y - y.mean(), yh - yh.mean()
    denom = np.sqrt(np.dot(dy, dy) * np.dot(dyh, dyh))
    pearson = float(np.dot(dy, dyh) / denom) if denom > 0 else float("nan")
    norms = np.linalg.norm(y) * np.linalg.norm(yh)
    cosine = float(np.dot(y, yh) / norms) if norms > 0 else float("nan")
    diff = y - yh
    return {
        "pearson": pearson,
        "cosine": cosine,
        "euclidean_global": float(np.linalg.norm(diff) / n),
        "manhattan_global": float(np.abs(diff).sum() / n),
    }


def rotation_angle(q: np.ndarray, q_hat: np.ndarray) -> np.ndarray:
    """Angle (rad) between unit quaternions, per row: θ = arccos(2⟨q, q̂⟩² − 1).

    Both are normalized first (a generated quaternion need not be unit). The square makes the
    angle independent of the hemisphere (q and -q are the same rotation). The argument is clipped
    to [-1, 1] against rounding.
    """
    q = np.asarray(q, dtype=np.float64)
    q_hat = np.asarray(q_hat, dtype=np.float64)
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    q_hat = q_hat / np.linalg.norm(q_hat, axis=-1, keepdims=True)
    dot = np.sum(q * q_hat, axis=-1)
    return np.arccos(np.clip(2.0 * dot * dot - 1.0, -1.0, 1.0))


@dataclass(frozen=True)
class StepErrors:
    """Per-step errors of one demonstration, each an array over the generated steps 1..T-1."""

    euclidean: np.ndarray
    manhattan: np.ndarray
    position: np.ndarray
    rotation: np.ndarray
    release_mismatch: np.ndarray
    release_cross_entropy: np.ndarray

    @property
    def n_steps(self) -> int:
        return int(self.euclidean.size)

    def means(self) -> dict[str, float]:
        """Mean of each error over the steps (NaN for a demo with no generated step)."""
        if self.n_steps == 0:
            return dict.fromkeys(STEPWISE_KEYS, float("nan"))
        return dict(zip(STEPWISE_KEYS, (float(np.mean(v)) for v in self._arrays()), strict=True))

    def _arrays(self) -> tuple[np.ndarray, ...]:
        return (
            self.euclidean,
            self.manhattan,
            self.position,
            self.rotation,
            self.release_mismatch,
            self.release_cross_entropy,
        )


#: Keys of the stepwise metrics (Eq. 20), in StepErrors order: the run of METRIC_KEYS from
#: ``euclidean_mean`` to ``release_cross_entropy``.
STEPWISE_KEYS: tuple[str, ...] = METRIC_KEYS[
    METRIC_KEYS.index("euclidean_mean") : METRIC_KEYS.index("release_cross_entropy") + 1
]


def step_errors(
    demo: np.ndarray, rollout: np.ndarray, threshold: float = RELEASE_THRESHOLD
) -> StepErrors:
    """Stepwise errors of one rollout against its demonstration (paper Eq. 20).

    For every generated step t = 1..T-1, with y_t, ŷ_t the output columns (x, y, z, q, g):

    - Euclidean ‖y_t − ŷ_t‖₂ and Manhattan ‖y_t − ŷ_t‖₁ distance;
    - position error ‖p_t − p̂_t‖₂ (metres);
    - rotation error arccos(2⟨q_t, q̂_t⟩² − 1) (radians, q̂ normalized; see ``rotation_angle``);
    - release mismatch [g_t > threshold] ≠ [ĝ_t > threshold] (its mean is the share of steps whose
      thresholded release differs);
    - release cross-entropy −(g_t log ĝ_t + (1 − g_t) log(1 − ĝ_t)), ĝ clipped to [ε, 1 − ε].
    """
    demo = np.asarray(demo, dtype=np.float64)
    rollout = np.asarray(rollout, dtype=np.float64)
    if demo.shape != rollout.shape:
        raise ValueError(f"demo {demo.shape} and rollout {rollout.shape} differ in shape")
    y, yh = demo[1:], rollout[1:]
    diff = y[:, OUTPUT_COLUMNS] - yh[:, OUTPUT_COLUMNS]
    g, gh = y[:, G], np.clip(yh[:, G], EPS, 1.0 - EPS)
    return StepErrors(
        euclidean=np.linalg.norm(diff, axis=1),
        manhattan=np.abs(diff).sum(axis=1),
        position=np.linalg.norm(y[:, POS] - yh[:, POS], axis=1),
        rotation=rotation_angle(y[:, QUAT], yh[:, QUAT]),
        release_mismatch=(released(y[:, G], threshold) != released(yh[:, G], threshold)).astype(
            np.float64
        ),
        release_cross_entropy=-(g * np.log(gh) + (1.0 - g) * np.log(1.0 - gh)),
    )


def stepwise_metrics(
    demos: Sequence[np.ndarray],
    rollouts: Sequence[np.ndarray],
    threshold: float = RELEASE_THRESHOLD,
) -> tuple[dict[str, float], list[StepErrors]]:
    """Stepwise metrics over a split (Eq. 20): each error averaged over all generated steps of all
    demonstrations together (a long demonstration weighs by its number of steps), plus the
    per-demonstration errors for the per-demo table."""
    per_demo = [step_errors(d, r, threshold) for d, r in zip(demos, rollouts, strict=True)]
    total = sum(e.n_steps for e in per_demo)
    if total == 0:
        return dict.fromkeys(STEPWISE_KEYS, float("nan")), per_demo
    out = {}
    for i, key in enumerate(STEPWISE_KEYS):
        out[key] = float(np.concatenate([e._arrays()[i] for e in per_demo]).mean())
    return out, per_demo
