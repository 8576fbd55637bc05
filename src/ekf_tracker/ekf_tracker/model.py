"""Constant-jerk motion model and the two measurement models of the winder EKF.

State (16,) float64, ordered by derivative blocks, world frame ``map`` (a filter with
measurement-bias states appends four, ``BIAS``)::

    index  0  1  2  3 |  4  5  6  7 |  8  9 10 11 | 12 13 14 15
           x  y  z  th| vx vy vz w  | ax ay az w' | jx jy jz w''

    metres, radians, and their 1st (m/s, rad/s), 2nd (m/s^2, rad/s^2) and
    3rd (m/s^3, rad/s^3) time derivatives.

``th`` (theta, the yaw of ``winder_base``) is continuous in the state: it is
never wrapped, so it grows by 2 pi per lap; only residuals are wrapped.

Transition (exact for a constant-jerk polynomial, not the paper's eq. 10)::

    F(T) = [[I, T I, T^2/2 I, T^3/6 I],
            [0,   I,     T I, T^2/2 I],
            [0,   0,       I,     T I],
            [0,   0,       0,       I]]      (I = 4x4 identity)

i.e. ``kron(F1(T), I4)`` with the 4x4 Taylor matrix F1 of one axis. The paper's
eq. 10 puts ``T I`` on the super-diagonal but zero on the diagonal of rows 2-3,
which would wipe the velocity and acceleration at every step.
"""

from __future__ import annotations

import math

import numpy as np

#: Number of states and of axes (x, y, z, theta).
DIM_X = 16
N_AXES = 4
#: Index slices of the derivative blocks.
POS = slice(0, 4)
VEL = slice(4, 8)
ACC = slice(8, 12)
JERK = slice(12, 16)
#: Index slice of the measurement-bias states (x, y, z, theta) of a filter that has them
#: (``EkfConfig.bias_sigma``): the four states after the motion states.
BIAS = slice(16, 20)
#: Index of theta and of its rate.
THETA = 3
OMEGA = 7
#: Names of the states, in order (for docs and diagnostics).
STATE_NAMES = ('x', 'y', 'z', 'theta', 'vx', 'vy', 'vz', 'omega',
               'ax', 'ay', 'az', 'omega_dot', 'jx', 'jy', 'jz', 'omega_ddot')

_I4 = np.eye(N_AXES)


def axis_transition(dt: float) -> np.ndarray:
    """(4, 4) transition of one axis (value, rate, 2nd, 3rd derivative) over ``dt`` s."""
    t2 = dt * dt / 2.0
    t3 = dt * dt * dt / 6.0
    return np.array([[1.0, dt, t2, t3],
                     [0.0, 1.0, dt, t2],
                     [0.0, 0.0, 1.0, dt],
                     [0.0, 0.0, 0.0, 1.0]])


def transition_matrix(dt: float) -> np.ndarray:
    """(16, 16) constant-jerk transition F(dt) in the derivative-block order.

    ``dt`` in seconds, may be negative (exact back-extrapolation of the mean).
    """
    return np.kron(axis_transition(dt), _I4)


def axis_white_snap_q(dt: float) -> np.ndarray:
    """(4, 4) discrete process noise of one axis for unit white-snap spectral density.

    Continuous model: d(jerk)/dt = w(t), E[w(t) w(s)] = q delta(t - s). The exact
    discretisation is Q_ij = q dt^(7-i-j) / ((3-i)! (3-j)! (7-i-j)), i, j = 0..3
    (0 = value, 3 = jerk); this function returns it for q = 1. ``dt`` >= 0 s.
    """
    dt = abs(dt)
    q = np.empty((4, 4))
    for i in range(4):
        for j in range(4):
            a, b = 3 - i, 3 - j
            q[i, j] = dt ** (a + b + 1) / (math.factorial(a) * math.factorial(b) * (a + b + 1))
    return q


def white_snap_q(dt: float, density: np.ndarray) -> np.ndarray:
    """(16, 16) discrete process noise over ``dt`` s for per-axis snap densities.

    ``density`` (4,): spectral densities of the snap of x, y, z (m^2/s^7) and of
    theta (rad^2/s^7).
    """
    return np.kron(axis_white_snap_q(dt), np.diag(np.asarray(density, dtype=float)))


def route_snap_amplitude(radius: float, lap_period: float) -> float:
    """Snap amplitude r w^4 (m/s^4) of x and y on a circle driven at w = 2 pi / lap.

    Each coordinate is a sinusoid: its snap has RMS value r w^4 / sqrt(2).
    """
    w = 2.0 * math.pi / lap_period
    return radius * w ** 4


def equivalent_snap_density(snap_rms: float, sigma_m: float, rate_hz: float) -> float:
    """White-snap density (m^2/s^7) that stands for a slowly varying snap of RMS ``snap_rms``.

    A constant-jerk filter with snap density q and measurements of variance
    sigma^2 at ``rate_hz`` has the steady-state bandwidth B = (q / r')^(1/8),
    r' = sigma^2 / rate (the noise density). A true snap s (slow against B) leaves a
    position lag ~ s / B^4, whose mean square we ask to equal the process-noise
    share of the position variance ~ q / B^7. Hence q = s_rms^2 / B, and with B
    from q: q = s_rms^(16/9) r'^(1/9). It depends only weakly (1/9 power) on sigma.
    """
    noise_density = sigma_m * sigma_m / rate_hz
    return snap_rms ** (16.0 / 9.0) * noise_density ** (1.0 / 9.0)


def wobble_snap_density(speed_sigma: float, horizon_s: float) -> float:
    """Snap density (m^2/s^7) of a white-snap process whose velocity sigma after ``horizon_s``
    is ``speed_sigma`` (m/s): var(v)(t) = q t^5 / 20.
    """
    return 20.0 * speed_sigma ** 2 / horizon_s ** 5


class FastModel:
    """Precomputed index/coefficient tables: F(dt) and white-snap Q(dt) in ~3 us.

    Same results as ``transition_matrix`` and ``white_snap_q`` (tested), built as
    ``coef * dt**power`` with the powers looked up from a table.
    """

    def __init__(self, density: np.ndarray | None = None) -> None:
        f_pow = np.zeros((DIM_X, DIM_X), dtype=int)
        f_coef = np.zeros((DIM_X, DIM_X))
        q_pow = np.zeros((DIM_X, DIM_X), dtype=int)
        q_coef = np.zeros((DIM_X, DIM_X))
        dens = np.zeros(N_AXES) if density is None else np.asarray(density, dtype=float)
        for i in range(4):
            for j in range(4):
                a, b = 3 - i, 3 - j
                for k in range(N_AXES):
                    r, c = 4 * i + k, 4 * j + k
                    if j >= i:
                        f_pow[r, c] = j - i
                        f_coef[r, c] = 1.0 / math.factorial(j - i)
                    q_pow[r, c] = a + b + 1
                    q_coef[r, c] = dens[k] / (math.factorial(a) * math.factorial(b) * (a + b + 1))
        self._f_pow, self._f_coef = f_pow, f_coef
        self._q_pow, self._q_coef = q_pow, q_coef
        self._powers = np.arange(8, dtype=float)

    def transition(self, dt: float) -> np.ndarray:
        """(16, 16) F(dt)."""
        return self._f_coef * (dt ** self._powers)[self._f_pow]

    def white_snap_q(self, dt: float) -> np.ndarray:
        """(16, 16) Q(dt) for the density given at construction (|dt| used)."""
        return self._q_coef * (abs(dt) ** self._powers)[self._q_pow]


# ---------------------------------------------------------------- measurement models
# The pose measurement (paper eq. 11) is the state's pose, H = [I4 0] (with the bias
# states, [I4 0 I4]); ``WinderEkf`` applies it directly.
def h_markers(x: np.ndarray, body_points: np.ndarray) -> np.ndarray:
    """(9,) predicted world positions of p1, p2, p3 (stacked) for the pose in the first
    four entries of ``x`` (x, y, z, theta: a state, or the measured pose + bias (4,)).

    ``body_points`` (3, 3): marker rows in ``winder_base`` (metres). Marker i is at
    (x, y, z) + Rz(theta) b_i; theta enters nonlinearly through the body offsets.
    """
    c, s = math.cos(x[THETA]), math.sin(x[THETA])
    bx, by, bz = body_points[:, 0], body_points[:, 1], body_points[:, 2]
    out = np.empty((3, 3))
    out[:, 0] = x[0] + c * bx - s * by
    out[:, 1] = x[1] + s * bx + c * by
    out[:, 2] = x[2] + bz
    return out.ravel()


def markers_jacobian_h(x: np.ndarray, body_points: np.ndarray) -> np.ndarray:
    """(9, 16) analytic Jacobian of ``h_markers`` at ``x`` (columns 4-15, the derivative
    blocks, are zero; the filter takes the first four, the pose).

    d p_i / d(x, y, z) = I3; d p_i / d theta = dRz/dtheta b_i
    = (-s bx - c by, c bx - s by, 0); zero for the derivative blocks.
    """
    c, s = math.cos(x[THETA]), math.sin(x[THETA])
    h = np.zeros((9, DIM_X))
    for i in range(3):
        bx, by = body_points[i, 0], body_points[i, 1]
        r = 3 * i
        h[r, 0] = 1.0
        h[r + 1, 1] = 1.0
        h[r + 2, 2] = 1.0
        h[r, THETA] = -s * bx - c * by
        h[r + 1, THETA] = c * bx - s * by
    return h


def wrap_pi(angle: float) -> float:
    """Wrap radians to (-pi, pi]."""
    wrapped = math.fmod(angle + math.pi, 2.0 * math.pi)
    if wrapped <= 0.0:
        wrapped += 2.0 * math.pi
    return wrapped - math.pi


def pose_residual(z: np.ndarray, hx: np.ndarray) -> np.ndarray:
    """Pose residual z - h(x) (4,) with the theta component wrapped to (-pi, pi]."""
    y = np.subtract(z, hx)
    y[3] = wrap_pi(float(y[3]))
    return y


# ---------------------------------------------------------------- truth helpers
def circle_state(route, t: float) -> np.ndarray:
    """(16,) exact state of the ``CircularRoute`` ``route`` at ``t`` s (all derivatives).

    theta continuous (azimuth + pi/2), z constant at the route height.
    """
    w = route.angular_rate
    phi = route.start_azimuth + w * t
    r = route.radius
    c, s = math.cos(phi), math.sin(phi)
    x = np.zeros(DIM_X)
    x[0:4] = [route.centre_x + r * c, route.centre_y + r * s, route.height, phi + 0.5 * math.pi]
    x[4:8] = [-r * w * s, r * w * c, 0.0, w]
    x[8:12] = [-r * w * w * c, -r * w * w * s, 0.0, 0.0]
    x[12:16] = [r * w ** 3 * s, -r * w ** 3 * c, 0.0, 0.0]
    return x
