"""mimic.flight: the one drag-flight model, checked against an independent integrator (scipy's
solve_ivp with this file's own right-hand side), closed forms and Monte Carlo noise."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.spatial.transform import Rotation

from mimic import flight
from mimic.physics import GRAVITY


def truth_flight(p0, v0, k, t, g=GRAVITY):
    """Positions [n, 3] of the drag flight at times ``t`` (s after the state), by RK45 with a
    right-hand side written here (not mimic's)."""

    def rhs(_t, y):
        v = y[3:]
        a = -k * np.linalg.norm(v) * v - np.array([0.0, 0.0, g])
        return np.concatenate([v, a])

    sol = solve_ivp(rhs, (0.0, float(t[-1])), np.r_[p0, v0], t_eval=t, rtol=1e-11, atol=1e-12)
    return sol.y[:3].T


P0 = np.array([0.2, -0.1, 1.4])
V0 = np.array([3.2, 0.6, 2.5])


def test_rk4_and_reference_agree_with_an_independent_integrator():
    t = np.linspace(0.0, 0.8, 81)
    ref = truth_flight(P0, V0, 0.12, t)
    rk4 = flight.integrate(np.r_[P0, V0][None], np.array([0.12]), GRAVITY, 0.01, 80)[0, :, :3]
    assert np.abs(rk4 - ref).max() < 1e-6
    uneven = np.diff(np.r_[0.0, np.sort(np.random.default_rng(1).uniform(0, 0.8, 60)), 0.8])
    rk4u = flight.integrate(np.r_[P0, V0][None], np.array([0.12]), GRAVITY, uneven)[0, :, :3]
    assert np.abs(rk4u[-1] - ref[-1]).max() < 1e-5
    dop = flight.solve_flight(P0, V0, 0.12, plane_z=0.0)
    assert dop is not None
    assert np.abs(np.asarray(dop.sol(t)).T[:, :3] - ref).max() < 1e-8
    # the RK4 crossing (Hermite inside the step) against the DOP853 event
    pts, when = flight.fly_to_plane(np.r_[P0, V0][None], 0.12, 0.0, h=0.01)
    assert np.linalg.norm(pts[0] - dop.crossing) < 1e-6
    assert when[0] == pytest.approx(dop.crossing_time, abs=1e-7)
    hit = flight.descend_to_plane(np.r_[P0, V0], 0.12, 0.0)
    assert np.linalg.norm(hit.point - dop.crossing) < 1e-6


def test_aiming_rk4_and_dop853_agree():
    target = np.array([-1.4, 0.4, 0.1])
    p0 = np.array([0.5, 0.1, 1.1])
    v_rk4 = flight.release_velocity(p0, target, np.radians(35.0), 0.15)
    v_dop = flight.solve_release_velocity(p0, target, np.radians(35.0), 0.15, plane_z=0.1)
    assert v_rk4 is not None
    assert np.linalg.norm(v_rk4 - v_dop) < 1e-6 * np.linalg.norm(v_dop)
    # drag-free: the closed form
    d, drop, e = 2.0, 1.0, np.radians(30.0)
    s = flight.drag_free_speed(d, drop, e)
    y = d * np.tan(e) - GRAVITY * d**2 / (2 * (s * np.cos(e)) ** 2)
    assert y == pytest.approx(-drop, abs=1e-12)


def _samples(rng, n=60, rate=100.0, noise=0.0, drop=0.0, k=0.15):
    t = np.arange(n) / rate
    if drop:
        keep = np.r_[True, rng.uniform(size=n - 2) > drop, True]
        keep[20:27] = False  # and one 70 ms gap
        t = t[keep]
    return t, truth_flight(P0, V0, k, t) + rng.normal(0.0, noise, (len(t), 3))


def test_fit_honours_uneven_sample_times():
    rng = np.random.default_rng(3)
    t, p = _samples(rng, drop=0.2, noise=0.0005)
    assert np.ptp(np.diff(t)) > 0.05  # uneven, with a gap
    fit = flight.fit_drag_flight(t, p)
    assert fit.k == pytest.approx(0.15, abs=0.03)
    assert np.abs(fit.state[:3] - P0).max() < 2e-3
    assert np.abs(fit.state[3:] - V0).max() < 0.03
    truth = flight.descend_to_plane(np.r_[P0, V0], 0.15, 0.0).point
    got = flight.descend_to_plane(fit.state, fit.k, 0.0).point
    assert np.linalg.norm(got - truth) < 0.01
    # the old uniform-spacing assumption puts the same samples decimetres off
    wrong = flight.fit_drag_flight(np.arange(len(t)) * 0.01, p)
    bad = flight.descend_to_plane(wrong.state, wrong.k, 0.0).point
    assert np.linalg.norm(bad - truth) > 0.1
    # fit_drag_state (the tuple form) is the same fit; t0 moves the state's time
    st, k, rms, _ = flight.fit_drag_state(t, p)
    assert np.array_equal(st, fit.state) and k == fit.k and rms == fit.rms
    later = flight.fit_drag_flight(t, p, t0=-0.05)
    back = flight.predict_positions(later, t[:1])
    assert np.linalg.norm(back[0] - fit.state[:3]) < 1e-4


def test_uniform_grid_fit_is_the_grid_rk4():
    rng = np.random.default_rng(4)
    t, p = _samples(rng, noise=0.001)
    fit = flight.fit_drag_flight(t, p)
    sim = flight.integrate(fit.state[None], np.array([fit.k]), GRAVITY, t[1] - t[0], len(t) - 1)
    assert np.allclose(sim[0, :, :3] - p, fit.residuals, atol=1e-12)


def test_soft_l1_loss_resists_outliers():
    rng = np.random.default_rng(5)
    t, p = _samples(rng, noise=0.001)
    p[10:14] += [0.0, 0.0, 0.06]  # a few samples of a wrong marker
    truth = flight.descend_to_plane(np.r_[P0, V0], 0.15, 0.0).point
    plain = flight.fit_drag_flight(t, p)
    robust = flight.fit_drag_flight(t, p, loss="soft_l1", f_scale=0.003)
    e_plain = np.linalg.norm(flight.descend_to_plane(plain.state, plain.k, 0.0).point - truth)
    e_rob = np.linalg.norm(flight.descend_to_plane(robust.state, robust.k, 0.0).point - truth)
    assert e_rob < 0.5 * e_plain
    assert e_rob < 0.01


@pytest.mark.parametrize("drag_k", [None, 0.15])
def test_target_sigma_matches_monte_carlo(drag_k):
    rng = np.random.default_rng(6)
    truth = flight.descend_to_plane(np.r_[P0, V0], 0.15, 0.0).point
    errs, sig = [], []
    for _ in range(40):
        t, p = _samples(rng, n=30, noise=0.002)
        fit = flight.fit_drag_flight(t, p, drag_k=drag_k)
        errs.append(np.linalg.norm(flight.descend_to_plane(fit.state, fit.k, 0.0).point - truth))
        sig.append(flight.target_sigma_m(fit, 0.0))
    rms = float(np.sqrt(np.mean(np.square(errs))))
    assert 0.7 < np.median(sig) / rms < 1.4


def test_target_sigma_includes_a_given_k_spread():
    rng = np.random.default_rng(7)
    truth_k = rng.normal(0.15, 0.03, 40)
    errs, sig, sig0 = [], [], []
    for k in truth_k:
        t = np.arange(30) / 100.0
        p = truth_flight(P0, V0, k, t) + rng.normal(0.0, 0.001, (30, 3))
        truth = flight.descend_to_plane(np.r_[P0, V0], k, 0.0).point
        fit = flight.fit_drag_flight(t, p, drag_k=0.15)  # the session's k, 0.15 +- 0.03
        errs.append(np.linalg.norm(flight.descend_to_plane(fit.state, 0.15, 0.0).point - truth))
        sig.append(flight.target_sigma_m(fit, 0.0, drag_k_sigma=0.03))
        sig0.append(flight.target_sigma_m(fit, 0.0))
    rms = float(np.sqrt(np.mean(np.square(errs))))
    assert 0.7 < np.median(sig) / rms < 1.4
    assert np.median(sig0) < 0.5 * np.median(sig)


def test_tail_error_and_expected_rms_follow_the_noise():
    rng = np.random.default_rng(8)
    t, p = _samples(rng, n=60, noise=0.001)
    assert flight.flight_tail_error_m(t, p) < 0.01
    hit = p.copy()
    hit[45:] += np.linspace(0, 0.1, 15)[:, None] * [1.0, 0.0, 0.0]  # a contact
    assert flight.flight_tail_error_m(t, hit) > 0.03
    # position and timing noise: the fit leaves about the expected rms
    sp, st = 0.001, 0.002
    tj = np.maximum(t + rng.normal(0.0, st, len(t)), 0.0)
    tj.sort()
    pj = truth_flight(P0, V0, 0.15, tj) + rng.normal(0.0, sp, (len(t), 3))
    fit = flight.fit_drag_flight(t, pj)  # fitted on the nominal stamps
    speed = np.linalg.norm(flight.integrate(np.r_[P0, V0][None], np.array([0.15]), GRAVITY,
                                            0.01, len(t) - 1)[0, :, 3:], axis=1)  # fmt: skip
    expect = flight.expected_fit_rms_m(sp, st, speed)
    assert expect == pytest.approx(np.sqrt(3 * sp**2 + np.mean(speed**2) * st**2))
    assert 0.7 < fit.rms / expect < 1.2


def _spinning(rng, offset, rev_s, n=50, noise=0.0005, roll_s=0.7):
    """A tumble at ``rev_s`` about a world axis, and the body rolling about its own x axis at
    ``roll_s`` rev/s (a constant axis alone leaves the offset's component along it unseen)."""
    t = np.arange(n) / 100.0
    com = truth_flight(P0, V0, 0.15, t)
    axis = rng.normal(size=3)
    axis /= np.linalg.norm(axis)
    r0 = Rotation.from_rotvec(rng.normal(size=3))
    roll_rate = 2 * np.pi * (roll_s if rev_s > 0 else 0.0)
    roll = Rotation.from_rotvec(np.outer(t, [roll_rate, 0.0, 0.0]))
    rot = Rotation.from_rotvec(np.outer(t, 2 * np.pi * rev_s * axis)) * r0 * roll
    tracked = com + rot.apply(offset) + rng.normal(0.0, noise, (n, 3))
    return t, tracked, rot.as_quat()


@pytest.mark.parametrize(("offset", "rev_s"), [([0.03, 0.0, 0.0], 1.0),
                                                ([0.01, -0.02, 0.025], 3.0)])  # fmt: skip
def test_pivot_offset_of_a_tumbling_body(offset, rev_s):
    rng = np.random.default_rng(9)
    offset = np.asarray(offset)
    t, p, q = _spinning(rng, offset, rev_s)
    truth = flight.descend_to_plane(np.r_[P0, V0], 0.15, 0.0).point
    fit = flight.fit_drag_flight(t, p, orientations=q)
    assert fit.offset is not None
    assert np.linalg.norm(fit.offset - offset) < 0.003
    assert np.linalg.norm(fit.state[:3] - P0) < 0.003
    got = flight.descend_to_plane(fit.state, fit.k, 0.0).point
    assert np.linalg.norm(got - truth) < 0.01
    assert fit.rms < 0.0015
    sigma = flight.target_sigma_m(fit, 0.0)
    assert 0 < sigma < 0.05
    # without the pivot mode the tracked point's wobble is left in the residuals
    plain = flight.fit_drag_flight(t, p)
    assert plain.rms > 3 * fit.rms


def test_pivot_offset_stays_zero_without_spin():
    rng = np.random.default_rng(10)
    t, p, q = _spinning(rng, np.array([0.03, 0.01, 0.0]), 0.0)
    fit = flight.fit_drag_flight(t, p, orientations=q)
    assert fit.offset is not None
    assert np.linalg.norm(fit.offset) < 1e-3
    plain = flight.fit_drag_flight(t, p)
    assert np.linalg.norm(fit.state - plain.state) < 1e-3


def test_pivot_offset_along_a_fixed_spin_axis_is_left_at_zero():
    """A spin about one fixed axis cannot show the offset's component along it (it moves with
    the centre of mass): that component stays at the prior's 0, the rest is found."""
    rng = np.random.default_rng(11)
    offset = np.array([0.02, 0.02, -0.01])
    t, p, q = _spinning(rng, offset, 2.0, roll_s=0.0)
    fit = flight.fit_drag_flight(t, p, orientations=q)
    assert fit.offset is not None
    w = Rotation.from_quat(q[1]) * Rotation.from_quat(q[0]).inv()
    axis_body = Rotation.from_quat(q[0]).inv().apply(w.as_rotvec() / np.linalg.norm(w.as_rotvec()))
    err = fit.offset - offset
    assert np.linalg.norm(err - (err @ axis_body) * axis_body) < 0.003
    assert abs(fit.offset @ axis_body) < 0.003


def test_epoch_sized_grid_times_are_a_uniform_grid():
    """Pre-processing's grid on epoch stamps (k / rate near 1.7e9 s) has intervals rounded by
    2.4e-7 s: still one RK4 step per interval, and the same fit as on a grid from 0."""
    rng = np.random.default_rng(12)
    t, p = _samples(rng, noise=0.001)
    epoch = (np.arange(len(t)) + 170_000_000_000) / 100.0
    assert np.ptp(np.diff(epoch)) > 1e-7
    a = flight.fit_drag_flight(t, p)
    b = flight.fit_drag_flight(epoch - epoch[0], p)
    assert np.abs(a.state - b.state).max() < 1e-5
    assert a.k == pytest.approx(b.k, abs=1e-4)
