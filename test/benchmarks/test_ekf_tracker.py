"""Cost of one EKF step, of ``predict_at``, of the Odometry message and of parsing the markers.

A step is one ``update_markers`` (9 values) or ``update_pose`` (4) of a converged filter:
validation + predict to the stamp + gate + update, 4,000 consecutive steps of a synthetic
stream, for the presets ``preset_config('tuned')`` (the shipped one: 20 states, four of them
the measurement bias) and ``preset_config('paper')`` (16 states), with both engines.

Targets are ratios to a reference timed in the same process (test/benchmarks/conftest.py):

* a step against ``plain_step``: the textbook gated EKF predict + update of the same state
  and measurement dimensions in plain numpy (F P F^T + Q, S = H P H^T + R, the NIS, K from
  a solve, Joseph form) with constant dense F, Q, H, R. The filter adds validation, F and Q
  for the step's dt, the nonlinear markers model and its Jacobian, the bias block and its
  bookkeeping;
* the numpy engine against the filterpy engine on the same stream (the numpy engine is
  there to be faster);
* ``predict_at`` against the plain predict (F x, F P F^T + Q) of the same dimension;
* ``odometry_from_filter`` against an Odometry filled inline from precomputed covariances;
* ``markers_from_cloud`` against ``np.frombuffer`` of the cloud's data into markers and
  covariances.

Measured by ``make bench`` on this 2-core VM, four runs at load average 1.5-2.6 (lowest -
highest ratio), and the targets, about 1.5 x the highest (docs/performance.md, "make bench"):

===========================================  ===============  ===============  ======
ratio                                        tuned            paper            target
===========================================  ===============  ===============  ======
markers step, numpy engine / plain numpy     3.08 - 3.16      2.72 - 2.80      5
pose step, numpy engine / plain numpy        3.19 - 3.27      2.71 - 2.76      5
markers step, filterpy engine / plain numpy  4.54 - 4.73      3.64 - 4.51      7
pose step, filterpy engine / plain numpy     4.45 - 4.66      4.00 - 4.26      7
markers step, numpy / filterpy engine        0.66 - 0.68      0.62 - 0.64      1
pose step, numpy / filterpy engine           0.69 - 0.72      0.65 - 0.67      1
predict_at / plain numpy predict             3.26 - 3.38      1.98 - 2.02      5, 3
odometry_from_filter / plain Odometry fill   3.78 - 3.85                       6
markers_from_cloud / np.frombuffer           3.34 - 3.40                       5
===========================================  ===============  ===============  ======

(For scale, the same runs: a markers step of the tuned preset 150-172 us with the numpy
engine and 223-256 us with filterpy, the plain numpy step 48-51 us.)
"""

import math

from nav_msgs.msg import Odometry
import numpy as np
import pytest

from ekf_tracker import synthetic as syn
from ekf_tracker.conversions import cloud_from_markers, markers_from_cloud, odometry_from_filter
from ekf_tracker.filter import WinderEkf
from ekf_tracker.presets import preset_config

PRESETS = ('tuned', 'paper')
MEASUREMENT_DIM = {'markers': 9, 'pose': 4}
#: target of step / plain_step, by engine and mode (both presets)
STEP_TARGET = {('numpy', 'markers'): 5.0, ('numpy', 'pose'): 5.0,
               ('filterpy', 'markers'): 7.0, ('filterpy', 'pose'): 7.0}
#: target of the numpy engine's step / the filterpy engine's, by mode (both presets)
ENGINE_TARGET = {'markers': 1.0, 'pose': 1.0}
PREDICT_AT_TARGET = {'tuned': 5.0, 'paper': 3.0}
ODOMETRY_TARGET = 6.0
PARSE_TARGET = 5.0

ROUNDS = 4000
SAMPLES = list(syn.stream(syn.SyntheticConfig(duration_s=60.0, drop_probability=0.0,
                                              burst_rate_hz=0.0)))


def stepper(mode, engine, config):
    """A converged filter and a function doing its next step (one sample of the stream)."""
    ekf = WinderEkf(config, engine=engine)
    for s in SAMPLES[:200]:                      # initialised and converged
        ekf.update_markers(s.t, s.markers, s.covs)
    it = iter(SAMPLES[200:])
    if mode == 'markers':
        def step():
            s = next(it)
            return ekf.update_markers(s.t, s.markers, s.covs)
    else:
        def step():
            s = next(it)
            return ekf.update_pose(s.t, s.pose, s.pose_cov)
    return ekf, step


def plain_predict(ekf):
    """The plain numpy predict of ``ekf``'s dimension: F x and F P F^T + Q, F, Q constant."""
    f, q = ekf.transition_and_noise(0.01)
    x, p = ekf.state.copy(), ekf.covariance.copy()

    def predict():
        return f @ x, f @ p @ f.T + q
    return predict


def plain_step(ekf, dim_z):
    """The textbook gated EKF step of ``ekf``'s state dimension and ``dim_z`` values, plain
    numpy, constant dense F, Q, H, R (the module doc)."""
    rng = np.random.default_rng(0)
    f, q = ekf.transition_and_noise(0.01)
    x, p = ekf.state.copy(), ekf.covariance.copy()
    h = rng.normal(0.0, 1.0, (dim_z, ekf.dim))
    r = np.eye(dim_z) * 1e-5
    z = h @ x + rng.normal(0.0, 3e-3, dim_z)
    eye = np.eye(ekf.dim)

    def step():
        xp = f @ x
        pp = f @ p @ f.T + q
        y = z - h @ xp
        pht = pp @ h.T
        s = h @ pht + r
        nis = y @ np.linalg.solve(s, y)
        k = np.linalg.solve(s, pht.T).T
        ikh = eye - k @ h
        return xp + k @ y, ikh @ pp @ ikh.T + k @ r @ k.T, nis
    return step


@pytest.mark.parametrize('engine', ['numpy', 'filterpy'])
@pytest.mark.parametrize('mode', ['markers', 'pose'])
@pytest.mark.parametrize('preset', PRESETS)
def test_predict_update_step(benchmark, ratio, mode, engine, preset):
    ekf, step = stepper(mode, engine, preset_config(preset))
    assert benchmark.pedantic(step, rounds=ROUNDS, iterations=1) == 'applied'
    assert ekf.counters['gated'] <= 2
    # fresh filters for the ratios: min_sample_s 1 ms keeps the calls within the stream
    ekf, step = stepper(mode, engine, preset_config(preset))
    ratio(step, plain_step(ekf, MEASUREMENT_DIM[mode]), STEP_TARGET[engine, mode],
          label='step / plain numpy step', min_sample_s=1e-3)
    if engine == 'numpy':
        _, filterpy_step = stepper(mode, 'filterpy', preset_config(preset))
        ekf, step = stepper(mode, engine, preset_config(preset))
        ratio(step, filterpy_step, ENGINE_TARGET[mode], label='numpy / filterpy engine',
              min_sample_s=1e-3)


@pytest.mark.parametrize('preset', PRESETS)
def test_predict_at(benchmark, ratio, preset):
    ekf, _ = stepper('markers', 'numpy', preset_config(preset))
    t = ekf.time + 0.005
    mean, _ = benchmark(ekf.predict_at, t)
    assert np.isfinite(mean).all()
    ratio(lambda: ekf.predict_at(t), plain_predict(ekf), PREDICT_AT_TARGET[preset],
          label='predict_at / plain numpy predict')


def test_odometry_message(benchmark, ratio):
    ekf, _ = stepper('markers', 'numpy', preset_config('tuned'))
    msg = benchmark(odometry_from_filter, ekf.time, 'map', 'winder_base', ekf.state,
                    ekf.covariance)
    assert msg.child_frame_id == 'winder_base'
    x = [float(v) for v in ekf.state[:8]]
    pose_cov = np.zeros((6, 6))
    pose_cov[np.ix_([0, 1, 2, 5], [0, 1, 2, 5])] = ekf.covariance[:4, :4]
    pose_cov, twist_cov = pose_cov.ravel(), np.eye(6).ravel()
    sec, nanosec = divmod(int(ekf.time * 1e9), 10 ** 9)

    def plain():
        out = Odometry()
        out.header.stamp.sec, out.header.stamp.nanosec = sec, nanosec
        out.header.frame_id, out.child_frame_id = 'map', 'winder_base'
        pose = out.pose.pose
        pose.position.x, pose.position.y, pose.position.z = x[0], x[1], x[2]
        pose.orientation.z, pose.orientation.w = math.sin(0.5 * x[3]), math.cos(0.5 * x[3])
        c, s = math.cos(x[3]), math.sin(x[3])
        twist = out.twist.twist
        twist.linear.x, twist.linear.y = c * x[4] + s * x[5], -s * x[4] + c * x[5]
        twist.linear.z, twist.angular.z = x[6], x[7]
        out.pose.covariance, out.twist.covariance = pose_cov, twist_cov
        return out

    assert plain().pose.pose.position.x == msg.pose.pose.position.x
    ratio(lambda: odometry_from_filter(ekf.time, 'map', 'winder_base', ekf.state,
                                       ekf.covariance),
          plain, ODOMETRY_TARGET, label='odometry_from_filter / plain Odometry fill')


def test_markers_from_cloud(benchmark, ratio):
    s = SAMPLES[0]
    msg = cloud_from_markers(s.t, s.markers, s.covs)
    _, markers, _ = benchmark(markers_from_cloud, msg)
    assert np.array_equal(markers, s.markers)
    rows, cols = [0, 0, 0, 1, 1, 2], [0, 1, 2, 1, 2, 2]

    def plain():
        data = np.frombuffer(msg.data, dtype=np.float64).reshape(3, -1)
        covs = np.empty((3, 3, 3))
        covs[:, rows, cols] = data[:, 3:9]
        covs[:, cols, rows] = data[:, 3:9]
        stamp = msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec
        return stamp, data[:, :3].copy(), covs

    assert np.array_equal(plain()[1], s.markers) and np.allclose(plain()[2], s.covs)
    ratio(lambda: markers_from_cloud(msg), plain, PARSE_TARGET,
          label='markers_from_cloud / np.frombuffer')
