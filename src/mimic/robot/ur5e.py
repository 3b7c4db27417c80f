"""UR5e kinematics from the published Denavit-Hartenberg parameters.

Standard (distal) DH convention, as published by Universal Robots ("DH parameters for
calculations of kinematics and dynamics"): the transform of link ``i`` is

    A_i = Rz(q_i) Tz(d_i) Tx(a_i) Rx(alpha_i)

and the flange pose is ``T_06 = A_1 A_2 ... A_6``. The closed-form inverse kinematics follows the
classic geometric solution for UR arms (shoulder left/right x wrist flip x elbow up/down = up to
eight branches); the Jacobian determinant factorizes as

    det J = a2 a3 sin(q3) sin(q5) (a2 cos q2 + a3 cos(q2 + q3) + d5 sin(q2 + q3 + q4))

which names the three singularities: elbow (sin q3 = 0, arm stretched or folded), wrist
(sin q5 = 0, axes 4 and 6 parallel) and shoulder (the wrist centre on the axis of joint 1, last
factor zero).

Every function accepts one configuration ``[6]`` (one pose ``[4, 4]``) or a batch ``[N, 6]``
(``[N, 4, 4]``) and is vectorized over the batch.
"""

from __future__ import annotations

import numpy as np

#: ROS joint names of a UR arm (ur_robot_driver), in DH order.
JOINT_NAMES: tuple[str, ...] = (
    "shoulder_pan_joint",
    "shoulder_lift_joint",
    "elbow_joint",
    "wrist_1_joint",
    "wrist_2_joint",
    "wrist_3_joint",
)

#: Published UR5e DH parameters (metres, radians).
DH_A: tuple[float, ...] = (0.0, -0.425, -0.3922, 0.0, 0.0, 0.0)
DH_D: tuple[float, ...] = (0.1625, 0.0, 0.0, 0.1333, 0.0997, 0.0996)
DH_ALPHA: tuple[float, ...] = (np.pi / 2, 0.0, 0.0, np.pi / 2, -np.pi / 2, 0.0)

#: Published link masses (kg), links 1..6.
LINK_MASSES: tuple[float, ...] = (3.761, 8.058, 2.846, 1.37, 1.3, 0.365)
#: Published centres of mass (metres) of links 1..6, each in its own DH frame i (the frame at the
#: distal end of link i, i.e. after A_i).
LINK_COMS: tuple[tuple[float, float, float], ...] = (
    (0.0, -0.02561, 0.00193),
    (0.2125, 0.0, 0.11336),
    (0.15, 0.0, 0.0265),
    (0.0, -0.0018, 0.01634),
    (0.0, 0.0018, 0.01634),
    (0.0, 0.0, -0.001159),
)

#: Joint position limits (rad): +-2 pi on every joint except the elbow (+-pi, self-collision).
JOINT_LOWER: tuple[float, ...] = (
    -2 * np.pi,
    -2 * np.pi,
    -np.pi,
    -2 * np.pi,
    -2 * np.pi,
    -2 * np.pi,
)
JOINT_UPPER: tuple[float, ...] = (2 * np.pi, 2 * np.pi, np.pi, 2 * np.pi, 2 * np.pi, 2 * np.pi)
#: Maximum joint speed of a UR5e (rad/s): 180 deg/s on every joint.
JOINT_SPEED_LIMIT: tuple[float, ...] = (np.pi,) * 6
#: Home configuration of the ur_robot_driver (arm pointing straight up).
HOME: tuple[float, ...] = (0.0, -np.pi / 2, 0.0, -np.pi / 2, 0.0, 0.0)


class DH:
    """Standard DH parameters of a 6-joint UR-type arm (the family's alpha pattern, d2 = d3 =
    0), as arrays: every function below takes one (``dh=``, default the UR5e's)."""

    def __init__(self, a: tuple[float, ...], d: tuple[float, ...], alpha: tuple[float, ...]):
        self.a = np.asarray(a, dtype=np.float64)
        self.d = np.asarray(d, dtype=np.float64)
        self.alpha = np.asarray(alpha, dtype=np.float64)
        self.ca = np.cos(self.alpha)
        self.sa = np.sin(self.alpha)
        self.ca[np.abs(self.ca) < 1e-15] = 0.0


#: The UR5e's DH parameters (the default of every function).
UR5E_DH = DH(DH_A, DH_D, DH_ALPHA)


def _batch(q: np.ndarray) -> tuple[np.ndarray, bool]:
    q = np.asarray(q, dtype=np.float64)
    if q.shape[-1] != 6:
        raise ValueError(f"joint vector must have 6 entries, got shape {q.shape}")
    single = q.ndim == 1
    return (q[None] if single else q.reshape(-1, 6)), single


def dh_transforms(q: np.ndarray, dh: DH = UR5E_DH) -> np.ndarray:
    """Per-link DH transforms ``A_i(q_i)``: ``[N, 6, 4, 4]`` for ``q`` of shape ``[N, 6]``."""
    _A, _D, _CA, _SA = dh.a, dh.d, dh.ca, dh.sa
    q = np.asarray(q, dtype=np.float64)
    ct, st = np.cos(q), np.sin(q)
    out = np.zeros(q.shape + (4, 4))
    out[..., 0, 0] = ct
    out[..., 0, 1] = -st * _CA
    out[..., 0, 2] = st * _SA
    out[..., 0, 3] = _A * ct
    out[..., 1, 0] = st
    out[..., 1, 1] = ct * _CA
    out[..., 1, 2] = -ct * _SA
    out[..., 1, 3] = _A * st
    out[..., 2, 1] = _SA
    out[..., 2, 2] = _CA
    out[..., 2, 3] = _D
    out[..., 3, 3] = 1.0
    return out


def link_frames(q: np.ndarray, dh: DH = UR5E_DH) -> np.ndarray:
    """Frames of the base and every link, ``[N, 7, 4, 4]`` (index 0 = base, 6 = flange)."""
    qb, _ = _batch(q)
    a = dh_transforms(qb, dh)
    frames = np.empty((len(qb), 7, 4, 4))
    frames[:, 0] = np.eye(4)
    for i in range(6):
        frames[:, i + 1] = frames[:, i] @ a[:, i]
    return frames


def fk(q: np.ndarray, tool: np.ndarray | None = None, dh: DH = UR5E_DH) -> np.ndarray:
    """Flange pose ``T_06`` (tool pose ``T_06 @ tool``): [6] -> [4, 4], [N, 6] -> [N, 4, 4]."""
    qb, single = _batch(q)
    a = dh_transforms(qb, dh)
    t = a[:, 0]
    for i in range(1, 6):
        t = t @ a[:, i]
    if tool is not None:
        t = t @ np.asarray(tool, dtype=np.float64)
    return t[0] if single else t


def jacobian(q: np.ndarray, tool: np.ndarray | None = None, dh: DH = UR5E_DH) -> np.ndarray:
    """Geometric Jacobian [6, 6] / [N, 6, 6] of the flange (or tool) point; rows (v, omega)."""
    qb, single = _batch(q)
    frames = link_frames(qb, dh)
    tip = frames[:, 6]
    if tool is not None:
        tip = tip @ np.asarray(tool, dtype=np.float64)
    p = tip[:, :3, 3]
    z = frames[:, :6, :3, 2]  # axis of joint i is z of frame i-1
    o = frames[:, :6, :3, 3]
    jv = np.cross(z, p[:, None, :] - o)
    jac = np.concatenate([jv, z], axis=2).transpose(0, 2, 1)
    return jac[0] if single else jac


def singularity_measures(q: np.ndarray, dh: DH = UR5E_DH) -> dict[str, np.ndarray]:
    """The three factors of det J (see module docstring), for each configuration.

    ``wrist`` = |sin q5|, ``elbow`` = |sin q3|, ``shoulder`` = distance (m) of the wrist centre from
    the singular surface |a2 cos q2 + a3 cos(q2+q3) + d5 sin(q2+q3+q4)|.
    """
    qb, single = _batch(q)
    q2, q3, q4, q5 = qb[:, 1], qb[:, 2], qb[:, 3], qb[:, 4]
    _A, _D = dh.a, dh.d
    shoulder = np.abs(_A[1] * np.cos(q2) + _A[2] * np.cos(q2 + q3) + _D[4] * np.sin(q2 + q3 + q4))
    out = {"wrist": np.abs(np.sin(q5)), "elbow": np.abs(np.sin(q3)), "shoulder": shoulder}
    return {k: (v[0] if single else v) for k, v in out.items()}


def _inv_h(t: np.ndarray) -> np.ndarray:
    r = t[..., :3, :3]
    out = np.zeros_like(t)
    rt = np.swapaxes(r, -1, -2)
    out[..., :3, :3] = rt
    out[..., :3, 3] = -np.einsum("...ij,...j->...i", rt, t[..., :3, 3])
    out[..., 3, 3] = 1.0
    return out


#: Why a branch of :func:`ik_all` has no solution (``return_reasons=True``).
IK_REASONS = {
    0: "solved",
    1: "wrist centre inside the shoulder offset cylinder (|p05_xy| < d4)",
    2: "flange out of the wrist's reach (|cos q5| > 1)",
    3: "wrist beyond the reach of the upper arm and forearm (|cos q3| > 1)",
    4: "numerically inaccurate (FK check failed)",
}


def ik_all(
    pose: np.ndarray,
    q6_free: float | np.ndarray = 0.0,
    tol: float = 1e-7,
    return_reasons: bool = False,
    dh: DH = UR5E_DH,
) -> tuple[np.ndarray, ...]:
    """All eight closed-form IK branches of flange poses ``[N, 4, 4]`` (or one ``[4, 4]``).

    Returns ``(q, valid)`` with ``q`` of shape ``[N, 8, 6]`` (angles wrapped to (-pi, pi]) and
    ``valid`` ``[N, 8]``. Branch index ``b = 4 * s1 + 2 * s5 + s3`` where ``s1`` picks the shoulder
    (left/right), ``s5`` the wrist (sign of q5) and ``s3`` the elbow (sign of q3). At a wrist
    singularity (sin q5 = 0) q6 is free: it is set to ``q6_free`` (a scalar or one value per pose,
    e.g. the previous waypoint's q6; if the wrist centre is then out of reach, the nearest q6
    that reaches it) and q4 absorbs the rest, so every valid branch still reaches the pose.
    With ``return_reasons`` a third array ``[N, 8]`` gives each branch's :data:`IK_REASONS` code.
    """
    t = np.asarray(pose, dtype=np.float64)
    single = t.ndim == 2
    t = t[None] if single else t.reshape(-1, 4, 4)
    n = len(t)
    a2, a3 = dh.a[1], dh.a[2]
    d4, d6 = dh.d[3], dh.d[5]
    r = t[:, :3, :3]
    p = t[:, :3, 3]
    q6_free = np.broadcast_to(np.asarray(q6_free, dtype=np.float64), (n,))

    # one [2, 2, 2] block of branches per pose, reshaped to [n, 8] at the end
    q: np.ndarray = np.zeros((n, 2, 2, 2, 6))
    valid: np.ndarray = np.ones((n, 2, 2, 2), dtype=bool)

    # q1: wrist centre p05 must lie at distance d4 from the axis of joint 1 (tangent lines).
    p05 = p - d6 * r[:, :, 2]
    rho = np.hypot(p05[:, 0], p05[:, 1])
    c = d4 / np.maximum(rho, 1e-300)
    ok1 = c <= 1.0 + tol
    phi = np.arccos(np.clip(c, -1.0, 1.0))
    psi = np.arctan2(p05[:, 1], p05[:, 0])
    q1 = np.stack([psi + phi + np.pi / 2, psi - phi + np.pi / 2], axis=1)  # [n, 2]
    valid &= ok1[:, None, None, None]
    reason = np.where(valid, 0, 1).astype(np.int8)

    q5, q6, sing5, ok5 = _wrist(t, q1, q6_free, tol, dh)
    valid &= ok5[:, :, None, None]
    reason[(reason == 0) & ~valid] = 2

    # Planar 3R problem for q2, q3, q4 in frame 1.
    tb = np.broadcast_to(t[:, None, None], (n, 2, 2, 4, 4))
    q1b = np.broadcast_to(q1[:, :, None], (n, 2, 2))
    c3, phi2, phi234 = _planar(tb, q1b, q5, q6, dh)
    ok3 = np.abs(c3) <= 1.0 + tol
    # At a wrist singularity not every q6 leaves the wrist centre within reach of the 2R chain:
    # take the feasible q6 nearest to q6_free (1 degree grid, then the planar solve is exact).
    redo = sing5 & ~ok3
    if redo.any():
        idx = np.nonzero(redo)
        has, *found = _reachable_q6(tb[idx], q1b[idx], q5[idx], q6[idx], dh)
        sel = tuple(i[has] for i in idx)
        for arr, value in zip((q6, c3, phi2, phi234), found, strict=True):
            arr[sel] = value[has]
        ok3 = np.abs(c3) <= 1.0 + tol
    q3a = np.arccos(np.clip(c3, -1.0, 1.0))
    q3 = np.stack([q3a, -q3a], axis=3)  # [n, 2, 2, 2]
    valid &= ok3[..., None]
    reason[(reason == 0) & ~valid] = 3
    q2 = phi2[..., None] - np.arctan2(a3 * np.sin(q3), a2 + a3 * np.cos(q3))
    # q4: the remaining rotation of the planar chain.
    q4 = phi234[..., None] - q2 - q3

    q[..., 0] = q1[:, :, None, None]
    q[..., 1] = q2
    q[..., 2] = q3
    q[..., 3] = q4
    q[..., 4] = q5[..., None]
    q[..., 5] = q6[..., None]
    q = wrap(q)
    q = q.reshape(n, 8, 6)
    valid = valid.reshape(n, 8)
    reason = reason.reshape(n, 8)
    # Accept only branches that really reach the pose (guards the clipped, borderline cases).
    if valid.any():
        err = pose_error(fk(q.reshape(-1, 6), dh=dh).reshape(n, 8, 4, 4), t[:, None])
        reason[valid & (err >= 1e-6)] = 4
        valid &= err < 1e-6
    if return_reasons:
        return (q[0], valid[0], reason[0]) if single else (q, valid, reason)
    return (q[0], valid[0]) if single else (q, valid)


def _wrist(
    t: np.ndarray, q1: np.ndarray, q6_free: np.ndarray, tol: float, dh: DH
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """q5 [n, 2, 2] and q6 of flange poses ``t`` [n, 4, 4] on both shoulders ``q1`` [n, 2]; q6 is
    ``q6_free`` where sin q5 ~ 0 (axes 4 and 6 parallel: ``sing5``); ``ok5`` [n, 2] where
    cos q5 is reachable."""
    d4, d6 = dh.d[3], dh.d[5]
    r, p = t[:, :3, :3], t[:, :3, 3]
    s1, c1 = np.sin(q1), np.cos(q1)
    # q5: cos q5 from the flange position along the shoulder normal, |sin q5| from the orientation.
    # (num, den) = sin(q5) (sin q6, cos q6) up to signs, so hypot(num, den) = |sin q5|; atan2 of the
    # two keeps q5 (and its sign, hence q6) accurate near the wrist singularity where arccos of
    # cos q5 ~ +-1 would amplify round-off.
    c5 = (p[:, None, 0] * s1 - p[:, None, 1] * c1 - d4) / d6
    ok5 = np.abs(c5) <= 1.0 + tol
    xx, xy = r[:, 0, 0], r[:, 0, 1]  # first row of R = x axis of base frame seen from the flange
    yx, yy = r[:, 1, 0], r[:, 1, 1]
    num = -xy[:, None] * s1 + yy[:, None] * c1
    den = xx[:, None] * s1 - yx[:, None] * c1
    s5mag = np.hypot(num, den)
    q5a = np.arctan2(s5mag, np.clip(c5, -1.0, 1.0))
    q5 = np.stack([q5a, -q5a], axis=2)  # [n, 2, 2]
    # q6 from the orientation; free (q6_free) where sin q5 ~ 0 (axes 4 and 6 parallel).
    sing5 = np.broadcast_to((s5mag < 1e-9)[:, :, None], q5.shape).copy()
    sgn = np.array([1.0, -1.0])[None, None, :]
    q6 = np.where(
        sing5, q6_free[:, None, None], np.arctan2(num[:, :, None] * sgn, den[:, :, None] * sgn)
    )
    return q5, q6, sing5, ok5


def _stretched_q6(
    tb: np.ndarray, q1b: np.ndarray, q5: np.ndarray, near: np.ndarray, dh: DH
) -> tuple[np.ndarray, ...]:
    """The q6 within one degree of ``near`` [m] that brings |cos q3| lowest (ternary search:
    the feasible set may be one point, the arm stretched at a wrist singularity), and the
    planar solution there (q6, c3, phi2, phi234, each [m])."""
    lo = near - np.deg2rad(1.0)
    hi = near + np.deg2rad(1.0)
    tr, q1r, q5r = tb[:, None], q1b[:, None], q5[:, None]
    for _ in range(60):
        m1, m2 = lo + (hi - lo) / 3, hi - (hi - lo) / 3
        f1 = np.abs(_planar(tr, q1r, q5r, m1[:, None], dh)[0][:, 0])
        f2 = np.abs(_planar(tr, q1r, q5r, m2[:, None], dh)[0][:, 0])
        lo, hi = np.where(f1 < f2, lo, m1), np.where(f1 < f2, m2, hi)
    mid = 0.5 * (lo + hi)
    c3m, phi2m, phi234m = (v[:, 0] for v in _planar(tr, q1r, q5r, mid[:, None], dh))
    return mid, c3m, phi2m, phi234m


def _reachable_q6(
    tb: np.ndarray, q1b: np.ndarray, q5: np.ndarray, q6: np.ndarray, dh: DH
) -> tuple[np.ndarray, ...]:
    """At a wrist singularity not every q6 leaves the wrist centre within reach of the 2R chain:
    the feasible q6 nearest to ``q6`` [m] (1 degree grid, then the planar solve is exact).
    Returns ``has`` [m] (a q6 was found) and q6, c3, phi2, phi234 [m] there."""
    steps = np.deg2rad(np.concatenate([[0.0], np.repeat(np.arange(1, 181), 2)]))
    steps[2::2] *= -1
    cand = q6[:, None] + steps[None, :]  # [m, 361]
    m = len(cand)
    tc = np.broadcast_to(tb[:, None], (m, len(steps), 4, 4))
    c3c, phi2c, phi234c = _planar(
        tc,
        np.repeat(q1b[:, None], len(steps), 1),
        np.repeat(q5[:, None], len(steps), 1),
        cand,
        dh,
    )
    feas = np.abs(c3c) <= 1.0 - 1e-12
    has = feas.any(axis=1)
    first = np.argmax(feas, axis=1)
    rows = np.arange(m)
    if not has.all():
        best = np.argmin(np.abs(c3c), axis=1)
        mid, c3m, phi2m, phi234m = _stretched_q6(tb, q1b, q5, cand[rows, best], dh)
        fill = ~has
        cand[rows[fill], first[fill]] = mid[fill]
        c3c[rows[fill], first[fill]] = c3m[fill]
        phi2c[rows[fill], first[fill]] = phi2m[fill]
        phi234c[rows[fill], first[fill]] = phi234m[fill]
        has = np.ones(m, dtype=bool)
    pick = (rows, first)
    return has, cand[pick], c3c[pick], phi2c[pick], phi234c[pick]


def _planar(
    t: np.ndarray, q1: np.ndarray, q5: np.ndarray, q6: np.ndarray, dh: DH = UR5E_DH
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Frame 4 seen from frame 1 for given q1, q5, q6: (cos q3, direction to frame 4, q2+q3+q4).

    With alpha1 = pi/2 the links 2-3 move in the x1-y1 plane; frame 4's origin there is
    a2 (c2, s2) + a3 (c23, s23), and its rotation is Rz(q2 + q3 + q4) Rx(pi/2).
    """
    qq = np.zeros(q1.shape + (6,))
    qq[..., 0] = q1
    qq[..., 4] = q5
    qq[..., 5] = q6
    a_all = dh_transforms(qq, dh)
    t14 = _inv_h(a_all[..., 0, :, :]) @ t @ _inv_h(a_all[..., 4, :, :] @ a_all[..., 5, :, :])
    px, py = t14[..., 0, 3], t14[..., 1, 3]
    a2, a3 = dh.a[1], dh.a[2]
    c3 = (px**2 + py**2 - a2**2 - a3**2) / (2 * a2 * a3)
    return c3, np.arctan2(py, px), np.arctan2(t14[..., 1, 0], t14[..., 0, 0])


def ik(
    pose: np.ndarray, tool: np.ndarray | None = None, q6_free: float = 0.0, dh: DH = UR5E_DH
) -> np.ndarray:
    """All valid IK solutions ``[k, 6]`` (k <= 8, angles in (-pi, pi]) for one pose ``[4, 4]``.

    ``pose`` is the flange pose, or the tool pose when ``tool`` (flange -> tool transform) is given.
    Distinct branches only (duplicates at singularities removed). ``k = 0``: unreachable.
    """
    t = np.asarray(pose, dtype=np.float64)
    if tool is not None:
        t = t @ _inv_h(np.asarray(tool, dtype=np.float64))
    q, valid = ik_all(t, q6_free=q6_free, dh=dh)
    sols = q[valid]
    if len(sols) < 2:
        return sols
    keep: list[np.ndarray] = []
    for s in sols:
        if all(np.max(np.abs(wrap(s - k))) > 1e-7 for k in keep):
            keep.append(s)
    return np.asarray(keep)


def wrap(q: np.ndarray) -> np.ndarray:
    """Wrap angles into (-pi, pi]."""
    return np.pi - np.mod(np.pi - np.asarray(q, dtype=np.float64), 2 * np.pi)


def pose_error(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Combined pose distance: position error (m) + rotation-matrix error (Frobenius), broadcast."""
    dp = np.linalg.norm(a[..., :3, 3] - b[..., :3, 3], axis=-1)
    dr = np.linalg.norm(a[..., :3, :3] - b[..., :3, :3], axis=(-2, -1))
    return dp + dr
