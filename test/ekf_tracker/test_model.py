import math

from hypothesis import given, settings
from hypothesis import strategies as st
import numpy as np
import pytest
from scipy.integrate import quad
from scipy.linalg import expm

from ekf_tracker import model
from lsvls_core.markers import MarkerLayout
from lsvls_core.route import CircularRoute

finite = st.floats(-1e3, 1e3, allow_nan=False)


@settings(max_examples=50, deadline=None)
@given(st.floats(-2.0, 2.0), st.lists(st.floats(-5, 5), min_size=4, max_size=4))
def test_transition_is_exact_for_a_cubic(dt, coeffs):
    # one axis: p(t) = c0 + c1 t + c2 t^2/2 + c3 t^3/6, exactly propagated by F
    c0, c1, c2, c3 = coeffs

    def derivs(t):
        return np.array([c0 + c1 * t + c2 * t * t / 2 + c3 * t ** 3 / 6,
                         c1 + c2 * t + c3 * t * t / 2, c2 + c3 * t, c3])

    t0 = 0.7
    assert np.allclose(model.axis_transition(dt) @ derivs(t0), derivs(t0 + dt), atol=1e-9)


def test_transition_block_layout_and_semigroup():
    f = model.transition_matrix(0.01)
    # block order [pos | vel | acc | jerk], each block 4 axes
    assert f[0, 4] == pytest.approx(0.01)        # x += T vx
    assert f[3, 7] == pytest.approx(0.01)        # theta += T w
    assert f[4, 8] == pytest.approx(0.01)        # vx += T ax
    assert f[0, 12] == pytest.approx(0.01 ** 3 / 6)
    assert np.allclose(np.diag(f), 1.0)          # paper eq. 10 zeroes this diagonal
    assert f[0, 1] == 0.0                        # no cross-axis coupling
    assert np.allclose(model.transition_matrix(0.3) @ model.transition_matrix(0.2),
                       model.transition_matrix(0.5))
    assert np.allclose(model.transition_matrix(-0.4) @ model.transition_matrix(0.4), np.eye(16))


def test_white_snap_q_matches_the_continuous_integral():
    # Q = int_0^T e^{A s} G q G^T e^{A^T s} ds for the chain d/dt [p v a j] = [v a j w]
    a = np.diag([1.0, 1.0, 1.0], k=1)
    g = np.array([0.0, 0.0, 0.0, 1.0])
    dt = 0.37
    expected = np.empty((4, 4))
    for i in range(4):
        for j in range(4):
            expected[i, j] = quad(lambda s, i=i, j=j: (expm(a * s) @ g)[i]
                                  * (expm(a * s) @ g)[j], 0.0, dt)[0]
    assert np.allclose(model.axis_white_snap_q(dt), expected, rtol=1e-8, atol=1e-14)
    q16 = model.white_snap_q(dt, [1.0, 2.0, 3.0, 4.0])
    assert q16[12 + 2, 12 + 2] == pytest.approx(3.0 * dt)
    assert np.all(np.linalg.eigvalsh(q16) > -1e-15)


@pytest.mark.parametrize('dt', [0.0, 0.01, 0.0123, -0.2, 1.5, 7.0])
def test_fast_model_equals_reference(dt):
    density = (3.2e-4, 1.1e-4, 1e-11, 1.3e-10)
    fast = model.FastModel(density)
    assert np.allclose(fast.transition(dt), model.transition_matrix(dt), rtol=1e-14, atol=0)
    assert np.allclose(fast.white_snap_q(dt), model.white_snap_q(dt, density), rtol=1e-12,
                       atol=0)


@settings(max_examples=100, deadline=None)
@given(finite, finite, st.floats(-2, 2), st.floats(-50, 50))
def test_marker_jacobian_matches_finite_differences(x, y, z, theta):
    body = MarkerLayout().body_points
    state = np.zeros(16)
    state[:4] = [x, y, z, theta]
    state[4:] = np.linspace(-1, 1, 12)
    jac = model.markers_jacobian_h(state, body)
    num = np.zeros((9, 16))
    eps = 1e-6
    for k in range(16):
        d = np.zeros(16)
        d[k] = eps
        num[:, k] = (model.h_markers(state + d, body)
                     - model.h_markers(state - d, body)) / (2 * eps)
    assert np.allclose(jac, num, atol=1e-6)


def test_h_markers_matches_the_layout():
    layout = MarkerLayout()
    state = np.zeros(16)
    state[:4] = [1.0, -2.0, 0.3, 2.0 + 4 * math.pi]       # continuous theta, 2 laps on
    assert np.allclose(model.h_markers(state, layout.body_points).reshape(3, 3),
                       layout.world_points(1.0, -2.0, 0.3, 2.0))


def test_pose_residual_wraps_theta():
    z = np.array([0.0, 0.0, 0.0, -math.pi + 0.01])
    hx = np.array([0.0, 0.0, 0.0, math.pi - 0.01 + 6 * math.pi])
    assert model.pose_residual(z, hx)[3] == pytest.approx(0.02)
    assert model.wrap_pi(-math.pi) == pytest.approx(math.pi)
    assert model.wrap_pi(math.pi) == pytest.approx(math.pi)


def test_circle_state_derivatives():
    route = CircularRoute()
    t, h = 3.3, 1e-4
    x0, xp, xm = (model.circle_state(route, t + d) for d in (0.0, h, -h))
    assert np.allclose((xp[:12] - xm[:12]) / (2 * h), x0[4:16], atol=1e-6)
    assert np.allclose(model.circle_state(route, t)[[0, 1, 2, 3, 4, 5, 7]], route.state_at(t))


def test_tuned_density_from_the_route():
    route = CircularRoute()
    s = model.route_snap_amplitude(route.radius, route.lap_period)
    assert s == pytest.approx(0.0301, abs=1e-4)
    q = model.equivalent_snap_density(s, 0.003, 100.0)
    assert 2e-4 < q < 5e-4
    # var(v) of the wobble after the horizon equals the asked sigma^2
    qw = model.wobble_snap_density(0.007, 17.94)
    assert qw * 17.94 ** 5 / 20 == pytest.approx(0.007 ** 2)
