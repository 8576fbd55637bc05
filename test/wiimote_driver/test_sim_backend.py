"""Statistics and behaviour of the simulated Wiimote (ROS-free)."""

import math

import numpy as np
import pytest

from lsvls_core.camera import focal_lengths_from_fov, PinholeCamera, rotation_look_at
from lsvls_core.markers import MarkerLayout
from wiimote_driver.sim_backend import (
    blob_size_from_depth,
    render_blobs,
    ScriptedTruth,
    SimParams,
    simulate_frames,
    SimulatedWiimote,
    TruthBuffer,
)

FX, FY = focal_lengths_from_fov(1024, 768, math.radians(45), math.radians(30))
QUIET = dict(phase_s=0.0, drift_ppm=0.0, clock_offset_s=0.0, dropout_prob=0.0,
             latency_jitter_s=0.0, shuffle_blobs=False)


def down_camera(camera_id=1, height=3.0):
    """Camera at (0, 0, height) looking straight down, image +u along world x."""
    pos = np.array([0.0, 0.0, height])
    return PinholeCamera(camera_id, pos, rotation_look_at(pos, [0, 0, 0], [1, 0, 0]), FX, FY)


def fixed(points):
    points = np.asarray(points, dtype=float)
    return lambda t: points


def pixel_of(cam, point):
    return cam.project(np.asarray(point, dtype=float)[None])[0]


# ---------------------------------------------------------------- clock
def test_frames_at_100_hz_on_the_camera_clock_with_drift():
    cam = down_camera()
    params = SimParams(**{**QUIET, 'phase_s': 0.004, 'drift_ppm': 500.0})
    sim = SimulatedWiimote(cam, fixed([[0, 0, 0]]), params, t0=10.0)
    frames = sim.frames_until(20.0)
    capture = np.array([f.capture_time for f in frames])
    period = 0.01 * (1 + 500e-6)
    assert capture[0] == pytest.approx(10.004)
    np.testing.assert_allclose(np.diff(capture), period, rtol=0, atol=1e-9)
    assert [f.index for f in frames] == list(range(len(frames)))
    # frames arriving by t = 20 s: captured by 20 - latency
    assert len(frames) == math.floor((20.0 - 0.010 - 10.004) / period) + 1
    stamps = np.array([f.stamp for f in frames])
    rate = (len(stamps) - 1) / (stamps[-1] - stamps[0])
    assert rate == pytest.approx(100.0 / (1 + 500e-6), rel=1e-9)


def test_seeded_clock_differs_per_camera_and_is_reproducible():
    a = SimulatedWiimote(down_camera(1), fixed([[0, 0, 0]]), seed=4)
    b = SimulatedWiimote(down_camera(2), fixed([[0, 0, 0]]), seed=4)
    a2 = SimulatedWiimote(down_camera(1), fixed([[0, 0, 0]]), seed=4)
    assert (a.phase_s, a.drift_ppm, a.clock_offset_s) == (a2.phase_s, a2.drift_ppm,
                                                         a2.clock_offset_s)
    assert a.phase_s != b.phase_s and a.drift_ppm != b.drift_ppm
    assert 0.0 <= a.phase_s < 0.01


def test_output_does_not_depend_on_the_polling_pattern():
    cam = down_camera()
    truth = fixed([[0, 0, 0], [0.3, 0.1, 0], [-0.2, 0.2, 0]])
    one = SimulatedWiimote(cam, truth, seed=9).frames_until(5.0)
    sim = SimulatedWiimote(cam, truth, seed=9)
    rng = np.random.default_rng(0)
    many = []
    t = 0.0
    while t < 5.0:
        t = min(5.0, t + rng.uniform(0.0, 0.02))
        many += sim.frames_until(t)
    assert len(one) == len(many)
    for f, g in zip(one, many):
        assert f.index == g.index and f.stamp == g.stamp
        np.testing.assert_array_equal(f.blobs, g.blobs)


# ---------------------------------------------------------------- latency, stamps
def test_latency_jitter_offset_and_fifo():
    cam = down_camera()
    params = SimParams(phase_s=0.0, drift_ppm=0.0, clock_offset_s=0.003, dropout_prob=0.0,
                       latency_mean_s=0.012, latency_jitter_s=0.002, nominal_latency_s=0.012)
    frames = SimulatedWiimote(cam, fixed([[0, 0, 0]]), params).frames_until(30.0)
    capture = np.array([f.capture_time for f in frames])
    arrival = np.array([f.arrival_time for f in frames])
    stamp = np.array([f.stamp for f in frames])
    assert (np.diff(arrival) >= 0).all(), 'the link is FIFO'
    latency = arrival - capture
    assert latency.mean() == pytest.approx(0.012, abs=3e-4)
    assert latency.std() == pytest.approx(0.002, rel=0.1)
    np.testing.assert_allclose(stamp, arrival + 0.003 - 0.012)
    error = stamp - capture
    assert error.mean() == pytest.approx(0.003, abs=3e-4)


# ---------------------------------------------------------------- image model
def test_pixel_noise_sigma():
    cam = down_camera()
    params = SimParams(**{**QUIET, 'pixel_noise_px': 0.7, 'quantize': False})
    frames = SimulatedWiimote(cam, fixed([[0.1, 0.05, 0.0]]), params).frames_until(40.0)
    uv = np.array([f.blobs[0, :2] for f in frames])
    true = pixel_of(cam, [0.1, 0.05, 0.0])
    assert len(uv) > 3900
    np.testing.assert_allclose(uv.mean(axis=0), true, atol=0.05)
    np.testing.assert_allclose(uv.std(axis=0), 0.7, rtol=0.05)


def test_quantisation_to_integer_pixels():
    cam = down_camera()
    params = SimParams(**{**QUIET, 'pixel_noise_px': 0.0})
    frames = SimulatedWiimote(cam, fixed([[0.1234, 0.0567, 0.0]]), params).frames_until(1.0)
    true = pixel_of(cam, [0.1234, 0.0567, 0.0])
    for f in frames:
        np.testing.assert_array_equal(f.blobs[0, :2], np.round(true))
        assert f.blobs[0, 2] == np.round(f.blobs[0, 2])


def test_dropout_fraction():
    cam = down_camera()
    params = SimParams(**{**QUIET, 'dropout_prob': 0.1})
    sim = SimulatedWiimote(cam, fixed([[0, 0, 0]]), params, seed=3)
    frames = sim.frames_until(100.0)
    expected = 100.0 / 0.01
    assert sim.stats.captured == pytest.approx(expected, abs=2)
    fraction = sim.stats.dropped / sim.stats.captured
    assert fraction == pytest.approx(0.1, abs=0.01)
    assert len(frames) + sim.in_flight == sim.stats.captured - sim.stats.dropped


def test_four_blob_cap_keeps_the_largest():
    cam = down_camera(height=3.0)
    near = [[0.2, 0.0, 2.0], [-0.1, 0.1, 2.0]]             # 1 m from the camera: size 8
    far = [[0.0, 0.0, 0.0], [0.3, 0.0, 0.0], [0.0, 0.3, 0.0], [-0.3, 0.0, 0.0]]  # size 3
    params = SimParams(**QUIET)
    sim = SimulatedWiimote(cam, fixed(near + far), params)
    frames = sim.frames_until(1.0)
    assert all(len(f.blobs) == 4 for f in frames)
    assert all(sorted(f.blobs[:, 2]) == [3, 3, 8, 8] for f in frames)
    assert sim.stats.blobs_capped == 2 * (len(frames) + sim.in_flight)


def test_out_of_frame_clipping():
    cam = down_camera(height=3.0)
    # half width of the footprint at 3 m: 3 * tan(22.5 deg) = 1.243 m
    points = [[0.0, 0.0, 0.0], [1.20, 0.0, 0.0], [1.30, 0.0, 0.0], [0.0, 0.9, 0.0],
              [0.0, 0.0, 3.5]]                                        # behind the camera
    sim = SimulatedWiimote(cam, fixed(points), SimParams(**QUIET))
    frames = sim.frames_until(1.0)
    for f in frames:
        assert len(f.blobs) == 2
        assert ((f.blobs[:, 0] >= 0) & (f.blobs[:, 0] <= 1023)
                & (f.blobs[:, 1] >= 0) & (f.blobs[:, 1] <= 767)).all()
    assert sim.stats.blobs_clipped == 2 * (len(frames) + sim.in_flight)


def test_blob_size_from_distance_and_range():
    np.testing.assert_array_equal(blob_size_from_depth([0.1, 1.0, 3.2, 100.0], 8.0),
                                  [15, 8, 2, 1])


def test_ghosts_and_misses():
    cam = down_camera()
    params = SimParams(**{**QUIET, 'ghost_prob': 0.2, 'blob_miss_prob': 0.1})
    sim = SimulatedWiimote(cam, fixed([[0, 0, 0], [0.2, 0, 0], [0, 0.2, 0]]), params, seed=1)
    frames = sim.frames_until(50.0)
    n = len(frames)
    assert sim.stats.ghosts / n == pytest.approx(0.2, abs=0.02)
    assert sim.stats.blobs_missed / (3 * n) == pytest.approx(0.1, abs=0.01)
    counts = np.array([len(f.blobs) for f in frames])
    assert counts.max() == 4


def test_shuffle_changes_order_not_content():
    cam = down_camera()
    truth = fixed([[0, 0, 0], [0.2, 0, 0], [0, 0.2, 0]])
    quiet = {**QUIET, 'pixel_noise_px': 0.0}
    ordered = SimulatedWiimote(cam, truth, SimParams(**quiet), seed=2).frames_until(1.0)
    shuffled = SimulatedWiimote(cam, truth, SimParams(**{**quiet, 'shuffle_blobs': True}),
                                seed=2).frames_until(1.0)
    firsts = set()
    for f, g in zip(ordered, shuffled):
        np.testing.assert_array_equal(np.sort(f.blobs, axis=0), np.sort(g.blobs, axis=0))
        firsts.add(tuple(g.blobs[0]))
    assert len(firsts) == 3


def test_render_blobs_without_truth():
    out = render_blobs(down_camera(), None, SimParams(), np.random.default_rng(0))
    assert out.shape == (0, 3)


def test_bad_params_raise():
    for bad in (dict(pixel_noise_px=math.nan), dict(dropout_prob=1.5), dict(rate_hz=0.0),
                dict(latency_mean_s=-0.1), dict(phase_s=0.02)):
        with pytest.raises(ValueError):
            SimParams(**bad)


# ---------------------------------------------------------------- sleep / wake
def test_sleep_and_wake():
    cam = down_camera()
    params = SimParams(**{**QUIET, 'wake_delay_s': 0.08})
    sim = SimulatedWiimote(cam, fixed([[0, 0, 0]]), params)
    sim.frames_until(1.005)
    sim.set_enabled(False, 1.005)
    late = sim.frames_until(3.0)
    # only the frame captured before the command, still in flight, arrives after it
    assert [f.capture_time for f in late] == [pytest.approx(1.0)]
    assert max(f.arrival_time for f in late) < 1.005 + 0.05
    sim.set_enabled(True, 3.0)
    woken = sim.frames_until(4.0)
    assert woken[0].capture_time >= 3.08 - 1e-9
    assert woken[0].capture_time < 3.08 + 0.01
    assert sim.set_enabled(True, 4.0) is None       # repeated command: no change
    assert len(woken) == pytest.approx(92, abs=1)


def test_clock_jump_is_skipped_not_replayed():
    params = SimParams(**{**QUIET, 'max_catch_up_s': 1.0})
    sim = SimulatedWiimote(down_camera(), fixed([[0, 0, 0]]), params, t0=0.0)
    assert len(sim.frames_until(0.5)) == 50
    frames = sim.frames_until(1e6)          # e.g. the first /clock message
    assert sim.stats.skipped_catch_up == pytest.approx(1e8 - 50 - 100, abs=2)
    # the frame in flight at 0.5 s, then the last second only
    assert frames[0].capture_time == pytest.approx(0.5)
    assert len(frames) == 1 + 100
    assert frames[1].capture_time >= 1e6 - 1.0 - 1e-6


def test_start_asleep():
    sim = SimulatedWiimote(down_camera(), fixed([[0, 0, 0]]), enabled=False)
    assert sim.frames_until(2.0) == []
    assert sim.frames_until(1e7) == []      # asleep time is skipped, not iterated
    sim = SimulatedWiimote(down_camera(), fixed([[0, 0, 0]]), enabled=False)
    sim.set_enabled(True, 2.0)
    assert sim.frames_until(2.5)


# ---------------------------------------------------------------- truth providers
def test_truth_buffer_interpolates_and_unwraps_yaw():
    layout = MarkerLayout()
    buf = TruthBuffer(layout, max_extrapolation_s=0.05)
    assert buf(0.0) is None
    buf.add(1.0, 0.0, 0.0, 0.3, math.pi - 0.1)
    buf.add(1.1, 1.0, 2.0, 0.3, -math.pi + 0.1)     # crosses +-pi: +0.2 rad
    np.testing.assert_allclose(buf.pose(1.05), [0.5, 1.0, 0.3, math.pi])
    np.testing.assert_allclose(buf(1.05), layout.world_points(0.5, 1.0, 0.3, math.pi))
    np.testing.assert_allclose(buf.pose(1.14), [1.4, 2.8, 0.3, math.pi + 0.18])
    assert buf(1.2) is None
    assert buf(0.99) is None
    assert not buf.add(1.2, math.nan, 0, 0, 0) and buf.rejected == 1
    buf.add(1.05, 0.5, 1.0, 0.3, math.pi)            # out of order: inserted
    assert len(buf) == 3
    np.testing.assert_allclose(buf.pose(1.025), [0.25, 0.5, 0.3, math.pi - 0.05])


def test_hidden_markers_give_frames_without_blobs(site):
    cam = site.camera(1)
    x, y = cam.position[0], cam.position[1]          # the winder right below camera 1
    truth = TruthBuffer(site.markers, max_extrapolation_s=10.0)
    for k in range(400):
        truth.add(k * 0.01, x, y, site.route.height, 0.0)
    truth.set_hidden(1.0, True)
    truth.set_hidden(2.0, False)
    assert not truth.hidden(0.99) and truth.hidden(1.0) and truth.hidden(1.99)
    assert not truth.hidden(2.0)
    assert truth(1.5) is None and truth(2.5) is not None
    sim = SimulatedWiimote(cam, truth, SimParams(dropout_prob=0.0), seed=1,
                           t0=0.0)
    frames = sim.frames_until(3.5)
    blobs = {round(f.capture_time, 2): f.blobs.shape[0] for f in frames}
    assert all(n == 0 for t, n in blobs.items() if 1.0 <= t < 1.95)
    assert all(n == 3 for t, n in blobs.items() if t < 0.95 or 2.05 <= t < 3.0)
    truth.set_hidden(math.nan, True)                   # ignored
    assert not truth.hidden(3.0)


def test_scripted_truth_follows_the_route(site):
    truth = ScriptedTruth(site.route, site.markers)
    for t in (0.0, 4.0, 17.94):
        x, y, z, yaw = truth.pose(t)
        assert math.hypot(x, y) == pytest.approx(site.route.radius)
        np.testing.assert_allclose(truth(t), site.markers.world_points(x, y, z, yaw))


def test_default_rig_camera_sees_the_scripted_winder_about_3s_per_lap(site):
    cam = site.camera(1)
    truth = ScriptedTruth(site.route, site.markers)
    frames = simulate_frames(cam, truth, 0.0, site.route.lap_period, seed=5)
    full = [f for f in frames if len(f.blobs) == 3]
    seen_s = len(full) * 0.01
    assert 2.0 < seen_s < 4.5
    for f in full:
        assert ((f.blobs[:, 2] >= 1) & (f.blobs[:, 2] <= 15)).all()


def test_a_capture_waits_for_late_truth_and_keeps_its_stamp():
    layout = MarkerLayout()
    cam = down_camera()
    truth = TruthBuffer(layout)
    params = SimParams(**QUIET, latency_mean_s=0.01, max_truth_wait_s=0.5)
    sim = SimulatedWiimote(cam, truth, params, seed=3)
    truth.add(0.0, 0.0, 0.0, 0.3, 0.0)
    assert all(len(f.blobs) == 3 for f in sim.frames_until(0.02))   # the capture at t = 0
    late = sim.frames_until(0.2)   # truth stops at 0: later captures wait for it
    assert late == [] and sim.stats.truth_waits >= 1 and sim.stats.no_truth == 0
    for k in range(1, 31):         # the truth arrives 0.2 s late, all at once
        truth.add(0.01 * k, 0.001 * k, 0.0, 0.3, 0.0)
    frames = sim.frames_until(0.2)
    assert [f.index for f in frames] == list(range(1, 20))
    for f in frames:               # interpolated truth, stamps as if delivered on time
        assert f.stamp == pytest.approx(f.capture_time)   # latency = the nominal one
        expected = cam.project(layout.world_points(0.1 * f.capture_time, 0.0, 0.3, 0.0))
        np.testing.assert_allclose(np.sort(f.blobs[:, 0]), np.sort(np.round(expected[:, 0])),
                                   atol=2.0)
    # the truth stops for good (newest sample 0.3 s): a capture waits 0.5 s, then it is
    # extrapolated (<= 0.1 s) or has no blobs
    frames = sim.frames_until(1.5)
    assert max(f.capture_time for f in frames) <= 1.0 + 1e-9
    assert all(len(f.blobs) == 0 for f in frames if f.capture_time > 0.41)
    assert sim.stats.no_truth > 50
