"""UR5e kinematics: FK against the DH geometry, IK round trips (all branches), Jacobian."""

from __future__ import annotations

import numpy as np
import pytest

from mimic.robot import ur5e


def _pose_err(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return ur5e.pose_error(a, b)


def test_fk_zero_pose_matches_dh_geometry():
    # q = 0: links 2 and 3 stretched along -x, wrist offsets along -y, d5 down.
    t = ur5e.fk(np.zeros(6))
    a, d = ur5e.DH_A, ur5e.DH_D
    assert np.allclose(t[:3, 3], [a[1] + a[2], -(d[3] + d[5]), d[0] - d[4]], atol=1e-12)
    assert np.allclose(t[:3, :3] @ t[:3, :3].T, np.eye(3), atol=1e-12)


def test_fk_batch_and_tool():
    rng = np.random.default_rng(3)
    q = rng.uniform(-np.pi, np.pi, (20, 6))
    tool = np.eye(4)
    tool[:3, 3] = [0.01, -0.02, 0.18]
    batch = ur5e.fk(q, tool=tool)
    for i in range(len(q)):
        assert np.allclose(batch[i], ur5e.fk(q[i]) @ tool, atol=1e-12)
    assert np.allclose(ur5e.link_frames(q)[:, 6], ur5e.fk(q), atol=1e-12)


def _check_all_branches(q: np.ndarray, expect_original: bool) -> None:
    target = ur5e.fk(q)
    sols, valid = ur5e.ik_all(target)
    assert valid.any(axis=1).all(), "every reachable pose has at least one branch"
    err = _pose_err(ur5e.fk(sols.reshape(-1, 6)).reshape(len(q), 8, 4, 4), target[:, None])
    assert err[valid].max() < 1e-6, "every returned branch reaches the pose"
    if expect_original:
        d = np.abs(ur5e.wrap(sols - q[:, None])).max(axis=2)
        d[~valid] = np.inf
        assert d.min(axis=1).max() < 1e-6, "the original configuration is among the branches"


def test_ik_round_trip_random_poses():
    rng = np.random.default_rng(0)
    q = rng.uniform(-np.pi, np.pi, (400, 6))
    q = q[(np.abs(np.sin(q[:, 4])) > 1e-3) & (np.abs(np.sin(q[:, 2])) > 1e-3)]
    _check_all_branches(q, expect_original=True)
    # a generic pose has eight distinct solutions
    _, valid = ur5e.ik_all(ur5e.fk(q))
    assert np.median(valid.sum(axis=1)) == 8


@pytest.mark.parametrize("q5", [0.0, 1e-12, 1e-9, 1e-7, np.pi, -np.pi + 1e-10])
def test_ik_wrist_singularities(q5):
    rng = np.random.default_rng(int(abs(q5) * 1e12) % 1000)
    q = rng.uniform(-np.pi, np.pi, (150, 6))
    q[:, 4] = q5
    q[::3, 2] = 0.0  # also elbow-stretched: doubly singular
    _check_all_branches(q, expect_original=False)


def test_ik_home_and_known_poses():
    for q in (np.array(ur5e.HOME), np.zeros(6), np.deg2rad([0, -60, 80, -105, 90, 0])):
        sols = ur5e.ik(ur5e.fk(q))
        assert len(sols) >= 1
        assert _pose_err(ur5e.fk(sols), ur5e.fk(q)[None]).max() < 1e-6
    q = np.deg2rad([10, -70, 90, -110, 80, 30])
    sols = ur5e.ik(ur5e.fk(q))
    assert len(sols) == 8
    assert np.abs(ur5e.wrap(sols - q)).max(axis=1).min() < 1e-9


def test_ik_with_tool_and_unreachable():
    tool = np.eye(4)
    tool[:3, 3] = [0.0, 0.0, 0.18]
    q = np.deg2rad([-20, -80, 100, -60, 70, 10])
    sols = ur5e.ik(ur5e.fk(q, tool=tool), tool=tool)
    assert np.abs(ur5e.wrap(sols - q)).max(axis=1).min() < 1e-9
    far = np.eye(4)
    far[:3, 3] = [1.5, 0.3, 0.5]
    assert len(ur5e.ik(far)) == 0
    # inside the shoulder cylinder (distance < d4 from the base axis) is unreachable too
    near = np.eye(4)
    near[:3, 3] = [0.0, 0.02, 0.5]
    near[:3, :3] = np.diag([1.0, -1.0, -1.0])
    assert len(ur5e.ik(near)) == 0
    _, valid, why = ur5e.ik_all(np.stack([far, near]), return_reasons=True)
    assert not valid.any()
    assert set(why[0]) == {3}  # beyond the reach of upper arm + forearm
    assert set(why[1]) == {1}  # inside the shoulder offset cylinder


def test_jacobian_matches_finite_differences_and_determinant():
    rng = np.random.default_rng(5)
    q = rng.uniform(-np.pi, np.pi, (10, 6))
    tool = np.eye(4)
    tool[:3, 3] = [0.0, 0.05, 0.18]
    jac = ur5e.jacobian(q, tool=tool)
    h = 1e-6
    for j in range(6):
        dq = np.zeros(6)
        dq[j] = h
        dp = (ur5e.fk(q + dq, tool)[:, :3, 3] - ur5e.fk(q - dq, tool)[:, :3, 3]) / (2 * h)
        assert np.allclose(jac[:, :3, j], dp, atol=1e-6)
    # det J = a2 a3 sin q3 sin q5 (a2 c2 + a3 c23 + d5 s234) (flange point)
    det = np.linalg.det(ur5e.jacobian(q))
    m = ur5e.singularity_measures(q)
    a2, a3 = ur5e.DH_A[1], ur5e.DH_A[2]
    assert np.allclose(np.abs(det), np.abs(a2 * a3) * m["wrist"] * m["elbow"] * m["shoulder"])


def test_published_constants():
    assert len(ur5e.JOINT_NAMES) == 6 and ur5e.JOINT_NAMES[2] == "elbow_joint"
    assert ur5e.DH_A == (0.0, -0.425, -0.3922, 0.0, 0.0, 0.0)
    assert ur5e.DH_D == (0.1625, 0.0, 0.0, 0.1333, 0.0997, 0.0996)
    assert abs(sum(ur5e.LINK_MASSES) - 17.7) < 0.1
    assert np.allclose(ur5e.JOINT_SPEED_LIMIT, np.pi)
