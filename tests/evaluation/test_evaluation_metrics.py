"""Metrics (Eq. 19-20) and throw ballistics (Eq. 21-25) on hand-made trajectories with known
answers."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from mimic.evaluation.ballistics import (
    flight_time,
    landing_point,
    release_state,
    throw_error,
    trajectory_landing,
)
from mimic.evaluation.metrics import (
    EPS,
    METRIC_KEYS,
    METRIC_UNITS,
    STEPWISE_KEYS,
    global_metrics,
    rotation_angle,
    step_errors,
    stepwise_metrics,
)
from mimic.features import POS, QUAT, G, release_index
from mimic.physics import GRAVITY

T = 50
RELEASE = 30
VEL = np.array([1.0, 0.5, 2.0])  # m/s, constant: finite differences are exact


def make_demo(n: int = T, release: int = RELEASE, vel: np.ndarray = VEL) -> np.ndarray:
    """A straight-line throw at constant velocity, a slowly yawing hand, release at ``release``."""
    seq = np.zeros((n, 12))
    t = np.arange(n) / 100.0
    seq[:, 0] = t
    seq[:, POS] = t[:, None] * vel
    seq[:, QUAT] = Rotation.from_euler("zx", np.c_[0.8 * t, 0.3 + 0 * t]).as_quat()
    seq[release:, G] = 1.0
    seq[:, 9:12] = [2.0, 0.5, -0.4]
    return seq


def landing_by_roots(p: np.ndarray, v: np.ndarray, h: float) -> np.ndarray:
    """Independent landing point: largest real root of the height polynomial (np.roots)."""
    roots = np.roots([-0.5 * GRAVITY, v[2], p[2] - h])
    t = max(r.real for r in roots if abs(r.imag) < 1e-12)
    return np.array([p[0] + v[0] * t, p[1] + v[1] * t, h])


# ---------------------------------------------------------------- ballistics


def test_horizontal_throw_from_height_lands_where_free_fall_says():
    t_fall = np.sqrt(2 * 1.2 / GRAVITY)
    land = landing_point(np.array([0.1, -0.2, 1.2]), np.array([3.0, 4.0, 0.0]), 0.0)
    np.testing.assert_allclose(land, [0.1 + 3 * t_fall, -0.2 + 4 * t_fall, 0.0], atol=1e-12)


def test_range_formula_for_release_at_plane_height():
    speed, angle = 5.0, np.deg2rad(35.0)
    v = np.array([speed * np.cos(angle), 0.0, speed * np.sin(angle)])
    land = landing_point(np.array([0.0, 0.0, 0.7]), v, 0.7)
    assert land[0] == pytest.approx(speed**2 * np.sin(2 * angle) / GRAVITY, rel=1e-12)
    assert flight_time(0.7, v[2], 0.7) == pytest.approx(2 * v[2] / GRAVITY)


def test_landing_is_vectorized_and_matches_polynomial_roots():
    rng = np.random.default_rng(0)
    p = rng.uniform([-1, -1, 0.5], [1, 1, 1.5], size=(20, 3))
    v = rng.uniform([-3, -3, -1], [3, 3, 4], size=(20, 3))
    h = rng.uniform(-0.5, 0.4, size=20)
    land = landing_point(p, v, h)
    assert land.shape == (20, 3)
    for i in range(20):
        np.testing.assert_allclose(land[i], landing_by_roots(p[i], v[i], h[i]), atol=1e-9)


def test_throw_that_never_reaches_the_plane_has_no_landing():
    assert np.isnan(flight_time(0.0, 1.0, 2.0))  # apex 0.05 m, plane at 2 m
    assert np.all(np.isnan(landing_point(np.zeros(3), np.array([1.0, 0, 1.0]), 2.0)[:2]))


def test_release_state_uses_backward_difference_times_rate():
    demo = make_demo()
    r, p, v = release_state(demo)
    assert r == RELEASE
    np.testing.assert_allclose(p, VEL * RELEASE / 100)
    np.testing.assert_allclose(v, VEL, atol=1e-9)
    assert release_index(np.zeros(5)) is None
    with pytest.raises(ValueError):
        release_state(make_demo(release=T + 5))


def test_trajectory_landing_matches_independent_solution():
    demo = make_demo()
    r, land = trajectory_landing(demo, plane_z=-0.3)
    assert r == RELEASE
    np.testing.assert_allclose(land, landing_by_roots(VEL * 0.3, VEL, -0.3), atol=1e-9)


# ---------------------------------------------------------------- global + stepwise metrics


def all_metrics(demo: np.ndarray, roll: np.ndarray) -> dict[str, float]:
    out = global_metrics([demo], [roll])
    out.update(stepwise_metrics([demo], [roll])[0])
    return out


def test_identical_rollout_is_perfect():
    demo = make_demo()
    m = all_metrics(demo, demo.copy())
    assert m["pearson"] == pytest.approx(1.0)
    assert m["cosine"] == pytest.approx(1.0)
    for key in ("euclidean_global", "manhattan_global", "euclidean_mean", "manhattan_mean"):
        assert m[key] == 0.0
    assert m["position_error"] == 0.0
    assert m["rotation_error"] == pytest.approx(0.0, abs=2e-7)  # arccos near 1 is ill-conditioned
    assert m["release_error"] == 0.0
    assert m["release_cross_entropy"] == pytest.approx(-np.log(1 - EPS), rel=1e-6)
    assert throw_error(demo, demo, -0.3) == 0.0


def test_shifted_rollout_has_the_shift_as_error():
    demo = make_demo()
    shift = np.array([0.1, -0.2, 0.0])
    roll = demo.copy()
    roll[:, POS] += shift
    m = all_metrics(demo, roll)
    d = np.linalg.norm(shift)
    n_elems = (T - 1) * 8
    assert m["position_error"] == pytest.approx(d)
    assert m["euclidean_mean"] == pytest.approx(d)
    assert m["manhattan_mean"] == pytest.approx(0.3)
    assert m["euclidean_global"] == pytest.approx(np.sqrt((T - 1) * d**2) / n_elems)
    assert m["manhattan_global"] == pytest.approx((T - 1) * 0.3 / n_elems)
    assert m["rotation_error"] == pytest.approx(0.0, abs=2e-7)
    assert m["cosine"] < 1.0
    # same release velocity, landing moved by the horizontal shift
    assert throw_error(demo, roll, -0.3) == pytest.approx(d)


def test_vertical_shift_changes_landing_by_the_closed_form():
    demo = make_demo()
    roll = demo.copy()
    roll[:, 3] += 0.25
    p = VEL * RELEASE / 100
    a = landing_by_roots(p, VEL, -0.3)
    b = landing_by_roots(p + [0, 0, 0.25], VEL, -0.3)
    assert throw_error(demo, roll, -0.3) == pytest.approx(np.linalg.norm(a - b), rel=1e-9)


def test_pearson_and_cosine_of_scaled_rollout():
    demo = make_demo()
    roll = demo.copy()
    roll[:, 1:9] *= 2.0  # every compared column doubled: perfectly correlated and parallel
    m = global_metrics([demo], [roll])
    assert m["pearson"] == pytest.approx(1.0)
    assert m["cosine"] == pytest.approx(1.0)
    roll[:, 1:9] = -demo[:, 1:9]
    assert global_metrics([demo], [roll])["pearson"] == pytest.approx(-1.0)


@pytest.mark.parametrize("angle", [0.05, 0.4, 1.3, 2.5])
def test_rotated_rollout_has_the_rotation_angle_as_error(angle):
    demo = make_demo()
    roll = demo.copy()
    extra = Rotation.from_rotvec(
        angle * np.array([0.3, -0.5, 0.8]) / np.linalg.norm([0.3, -0.5, 0.8])
    )
    roll[:, QUAT] = (Rotation.from_quat(demo[:, QUAT]) * extra).as_quat()
    m = all_metrics(demo, roll)
    assert m["rotation_error"] == pytest.approx(angle, rel=1e-6)
    assert m["position_error"] == 0.0


def test_rotation_error_ignores_hemisphere_and_scale():
    q = Rotation.from_euler("xyz", [0.2, -0.4, 1.0]).as_quat()
    assert rotation_angle(q, -q) == pytest.approx(0.0, abs=2e-7)
    assert rotation_angle(q, 3.0 * q) == pytest.approx(0.0, abs=2e-7)
    r = Rotation.from_quat(q) * Rotation.from_rotvec([0, 0, 0.7])
    assert rotation_angle(q, -2.0 * r.as_quat()) == pytest.approx(0.7)


def test_never_released_rollout():
    demo = make_demo()
    roll = demo.copy()
    roll[:, G] = 0.0
    m = all_metrics(demo, roll)
    share = (T - RELEASE) / (T - 1)
    assert m["release_error"] == pytest.approx(share)
    assert m["release_cross_entropy"] == pytest.approx(
        share * -np.log(EPS) + (1 - share) * -np.log(1 - EPS)
    )
    assert throw_error(demo, roll, -0.3) == np.inf
    assert trajectory_landing(roll, -0.3)[0] is None


def test_early_release():
    demo = make_demo()
    early = 10
    roll = demo.copy()
    roll[:, G] = 0.0
    roll[early:, G] = 0.9  # a probability above the threshold counts as released
    m = all_metrics(demo, roll)
    assert m["release_error"] == pytest.approx((RELEASE - early) / (T - 1))
    a = landing_by_roots(VEL * RELEASE / 100, VEL, -0.3)
    b = landing_by_roots(VEL * early / 100, VEL, -0.3)
    assert throw_error(demo, roll, -0.3) == pytest.approx(np.linalg.norm(a - b), rel=1e-9)
    # on the same line at constant velocity, releasing 0.2 s earlier lands 0.2 s of
    # horizontal travel short (plus the extra fall time from a lower point)
    assert np.linalg.norm(a - b) > 0.2 * np.linalg.norm(VEL[:2])


def test_stepwise_means_weigh_demos_by_their_steps():
    long, short = make_demo(60), make_demo(11)
    shifted_short = short.copy()
    shifted_short[:, 1] += 0.5
    m, per = stepwise_metrics([long, short], [long, shifted_short])
    assert [e.n_steps for e in per] == [59, 10]
    assert per[1].means()["position_error"] == pytest.approx(0.5)
    assert m["position_error"] == pytest.approx(0.5 * 10 / 69)


def test_one_metric_key_list():
    """metrics.json's keys, their units and the stepwise keys are one declaration: the stepwise
    means come out under their metrics.json names, in its order."""
    demo = make_demo(20)
    means = step_errors(demo, demo).means()
    assert list(means) == list(STEPWISE_KEYS) == [k for k in METRIC_KEYS if k in means]
    assert len(STEPWISE_KEYS) == 6 and tuple(METRIC_UNITS) == METRIC_KEYS
    assert stepwise_metrics([demo], [demo])[0].keys() == means.keys()


def test_shape_mismatch_is_an_error():
    with pytest.raises(ValueError):
        step_errors(make_demo(10), make_demo(11))
    with pytest.raises(ValueError):
        global_metrics([make_demo(10)], [make_demo(11)])
