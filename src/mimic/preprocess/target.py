"""Step 5 (paper Fig. 4): the target, where the object's flight crosses the plane z = plane_z.

Two fits of the free-fall samples (times relative to the first free-fall sample):

* ``parabola`` (the paper): x(t), y(t) linear and z(t) quadratic (``numpy.polyfit``), intersected
  with the plane analytically (the descending root);
* ``drag``: the flight of a body with quadratic air drag, ``a = -g e_z - k |v| v``. The initial
  position, velocity and (unless given) the drag coefficient ``k`` are fitted to the samples
  (:func:`mimic.flight.fit_drag_flight`, on the samples' own times), then the flight is
  integrated on to the plane (:func:`mimic.flight.descend_to_plane`). The flight physics,
  integrator and crossing live in :mod:`mimic.flight`; ``integrate_drag``, ``fit_drag_state``
  and ``drag_bounds`` are re-exported here under their old names.

Empty PET bottles have a terminal speed of only 6-10 m/s, so at throwing speeds drag decelerates
them by a sizeable fraction of g; the parabola then lands the target centimetres too far.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mimic.flight import (
    NoCrossing,
    _hermite_crossing,  # noqa: F401  (re-exported: the name other modules imported)
    descend_to_plane,
    drag_bounds,
    fit_drag_state,
    integrate_drag,
)
from mimic.physics import GRAVITY

__all__ = [
    "FlightFit",
    "TargetError",
    "drag_bounds",
    "fit_drag",
    "fit_drag_state",
    "fit_flight",
    "fit_parabola",
    "integrate_drag",
    "shrink_drag",
]


class TargetError(Exception):
    """The target of one demonstration cannot be computed; ``code`` is the summary category."""

    def __init__(self, code: str, detail: str) -> None:
        self.code = code
        self.detail = detail
        super().__init__(f"{code}: {detail}")


@dataclass
class FlightFit:
    """A fitted flight: the target, when it is reached, and the fitted curve for the figures."""

    method: str
    target: np.ndarray  # [3] world, z = plane_z
    crossing_time: float  # seconds after the first free-fall sample
    curve_t: np.ndarray  # seconds after the first free-fall sample
    curve_p: np.ndarray  # [n, 3] fitted flight from the segment start to the plane
    rms: float  # RMS residual of the fit over the free-fall samples (m)
    drag_k: float | None = None
    state: np.ndarray | None = None  # drag fit: (p, v) at the first free-fall sample


def fit_parabola(
    tau: np.ndarray, p: np.ndarray, plane_z: float, tau_min: float = -np.inf
) -> FlightFit:
    """Fig. 4: x, y linear and z quadratic in ``tau``; the target where z descends to ``plane_z``.

    ``tau_min`` (e.g. the release time on the same clock) bounds how early the crossing may be.
    """
    cx = np.polyfit(tau, p[:, 0], 1)
    cy = np.polyfit(tau, p[:, 1], 1)
    cz = np.polyfit(tau, p[:, 2], 2)
    a, b, c = cz
    fitted = np.column_stack([np.polyval(cx, tau), np.polyval(cy, tau), np.polyval(cz, tau)])
    rms = float(np.sqrt(np.mean(np.sum((fitted - p) ** 2, axis=1))))
    if not a < 0:
        raise TargetError(
            "fit_failed", f"the fitted flight is not falling (z'' = {2 * a:.2f} m/s^2)"
        )
    disc = b * b - 4 * a * (c - plane_z)
    if disc < 0:
        raise TargetError(
            "no_plane_crossing",
            f"the flight's apex ({c - b * b / (4 * a):.3f} m) is below the target plane "
            f"z = {plane_z} m",
        )
    root = (-b - np.sqrt(disc)) / (2 * a)  # a < 0: the larger root, where z descends
    if root < tau_min:
        raise TargetError("no_plane_crossing", "the flight crosses the target plane before release")
    curve_t = np.linspace(tau[0], root, 100)
    curve_p = np.column_stack(
        [np.polyval(cx, curve_t), np.polyval(cy, curve_t), np.polyval(cz, curve_t)]
    )
    target = np.array([np.polyval(cx, root), np.polyval(cy, root), plane_z])
    return FlightFit("parabola", target, float(root), curve_t, curve_p, rms)


def shrink_drag(
    k: np.ndarray, k_std: np.ndarray, bounds: tuple[float, float]
) -> tuple[np.ndarray, float | None, float]:
    """Per-throw drag coefficients shrunk toward the session's (empirical Bayes).

    Each throw's free fit gives ``k_i`` with standard error ``s_i`` (inf where the flight does
    not identify k: too short or slow, or the fit ended on a bound). The session estimate
    ``k_s`` is the median of the identified ``k_i``; the spread between
    throws ``tau`` is their robust variance (1.4826 MAD squared) less the typical fit variance
    (median ``s_i^2``), at least 0. Each throw then gets the precision-weighted mean
    ``(k_i / s_i^2 + k_s / tau^2) / (1 / s_i^2 + 1 / tau^2)``: a well-identified throw keeps
    its own k, a poorly identified one gets the session's, and with no real spread between
    throws (tau = 0) all get ``k_s``. Returns (per-throw k, k_s, tau); with no identified
    throw, k_s is None and the bounded free fits are returned as they are.
    """
    k = np.clip(np.asarray(k, dtype=np.float64), *bounds)
    s = np.asarray(k_std, dtype=np.float64)
    ident = np.isfinite(s) & (s > 0)
    if not ident.any():
        return k, None, 0.0
    k_s = float(np.median(k[ident]))
    if ident.sum() >= 3:
        mad = 1.4826 * float(np.median(np.abs(k[ident] - k_s)))
        tau2 = max(0.0, mad**2 - float(np.median(s[ident] ** 2)))
    else:
        tau2 = 0.0
    out = np.full(len(k), k_s)
    if tau2 > 0:
        w = np.where(ident, tau2 / (tau2 + np.where(ident, s, 1.0) ** 2), 0.0)
        out = w * k + (1.0 - w) * k_s
    return np.clip(out, *bounds), k_s, float(np.sqrt(tau2))


def fit_drag(
    tau: np.ndarray,
    p: np.ndarray,
    plane_z: float,
    *,
    gravity: float = GRAVITY,
    drag_k: float | None = None,
    max_extrapolation_s: float = 3.0,
    tau_min: float = -np.inf,
    initial_state: np.ndarray | None = None,
) -> FlightFit:
    """Drag-aware target: least-squares fit of the quadratic-drag flight, integrated to the plane.

    ``tau`` starts at 0 (uneven spacing and gaps are honoured). With ``drag_k`` None, k (1/m)
    is fitted together with the initial state.
    """
    x, k_fit, rms, _ = fit_drag_state(
        tau, p, gravity=gravity, drag_k=drag_k, initial_state=initial_state
    )
    try:
        hit = descend_to_plane(
            x, k_fit, plane_z, gravity, h=0.01, max_time=max_extrapolation_s, t_min=tau_min
        )
    except NoCrossing as exc:
        why = "the flight crosses the target plane before release" if exc.early else str(exc)
        raise TargetError("no_plane_crossing", why) from None
    return FlightFit("drag", hit.point, hit.time, hit.curve_t, hit.curve_p, rms, k_fit, x)


def fit_flight(
    method: str,
    tau: np.ndarray,
    p: np.ndarray,
    plane_z: float,
    *,
    gravity: float = GRAVITY,
    drag_k: float | None = None,
    max_extrapolation_s: float = 3.0,
    tau_min: float = -np.inf,
    initial_state: np.ndarray | None = None,
) -> FlightFit:
    """Dispatch to ``fit_parabola`` or ``fit_drag`` (``method`` "parabola" or "drag")."""
    if method == "parabola":
        return fit_parabola(tau, p, plane_z, tau_min)
    if method == "drag":
        return fit_drag(
            tau,
            p,
            plane_z,
            gravity=gravity,
            drag_k=drag_k,
            max_extrapolation_s=max_extrapolation_s,
            tau_min=tau_min,
            initial_state=initial_state,
        )
    raise ValueError(f"unknown target method {method!r}")
