"""The realism sources of the simulated Wiimote (ROS-free): statistics, geometry, schedules."""

import math

from hypothesis import example, given, settings
from hypothesis import strategies as st
import numpy as np
import pytest

from lsvls_core.camera import focal_lengths_from_fov, PinholeCamera, rotation_look_at
from wiimote_driver.sim_backend import (
    REALISTIC,
    render_blobs,
    ScriptedTruth,
    SimParams,
    SimulatedWiimote,
)
from wiimote_driver.sim_faults import (
    BLOCK_FRAMES,
    BurstLoss,
    camera_noise_factor,
    CameraEvent,
    EventTimeline,
    LateBursts,
    occluded_by_cylinder,
    parse_camera_events,
    parse_world_ghosts,
    static_ghost_pixels,
    SUPERVISION_TIMEOUT_S,
)

FX, FY = focal_lengths_from_fov(1024, 768, math.radians(45), math.radians(30))
#: every source off, clock ideal: each test switches on the one it measures
QUIET = dict(phase_s=0.0, drift_ppm=0.0, clock_offset_s=0.0, dropout_prob=0.0,
             latency_jitter_s=0.0, shuffle_blobs=False)


def down_camera(camera_id=1, height=3.0, x=0.0, y=0.0):
    pos = np.array([x, y, height])
    return PinholeCamera(camera_id, pos, rotation_look_at(pos, [x, y, 0], [1, 0, 0]), FX, FY)


def fixed(points):
    points = np.asarray(points, dtype=float)
    return lambda t: points


def run(params, truth, t_end, camera=None, seed=0, t0=0.0):
    sim = SimulatedWiimote(camera or down_camera(), truth, params, seed=seed, t0=t0)
    return sim, sim.frames_until(t_end)


# ---------------------------------------------------------------- a. pixel noise and size
def test_camera_noise_factor_is_lognormal_per_camera_and_reproducible():
    factors = np.array([camera_noise_factor(7, cid, 0.2) for cid in range(1, 2001)])
    assert np.log(factors).std() == pytest.approx(0.2, rel=0.05)
    assert abs(np.log(factors).mean()) < 0.02
    assert camera_noise_factor(7, 3, 0.2) == camera_noise_factor(7, 3, 0.2)
    assert camera_noise_factor(7, 3, 0.2) != camera_noise_factor(8, 3, 0.2)
    assert camera_noise_factor(7, 3, 0.0) == 1.0


def test_noise_grows_for_smaller_farther_blobs():
    near, far = [0.1, 0.0, 2.0], [-0.1, 0.0, 0.0]     # depth 1 m (size 8) and 3 m (2.67)
    params = SimParams(**{**QUIET, 'quantize': False, 'pixel_noise_size_exponent': 1.0})
    sim, frames = run(params, fixed([near, far]), 40.0)
    uv = np.array([f.blobs[:, :2] for f in frames])          # (N, 2 blobs, 2)
    std = uv.std(axis=0).mean(axis=1)
    assert std[0] == pytest.approx(0.5 * 2.5 / 8.0, rel=0.05)
    assert std[1] == pytest.approx(0.5 * 2.5 / (8.0 / 3.0), rel=0.05)


def test_per_camera_factor_scales_the_noise():
    params = SimParams(**{**QUIET, 'quantize': False, 'pixel_noise_camera_spread': 0.3})
    for cid in (1, 2):
        sim, frames = run(params, fixed([[0.1, 0.05, 0.0]]), 20.0, camera=down_camera(cid))
        uv = np.array([f.blobs[0, :2] for f in frames])
        assert uv.std(axis=0).mean() == pytest.approx(0.5 * sim.noise_factor, rel=0.06)


def test_blob_size_noise_flickers_the_reported_size():
    params = SimParams(**{**QUIET, 'blob_size_noise': 0.5})
    sim, frames = run(params, fixed([[0.0, 0.0, 1.0]]), 50.0)   # depth 2 m: size 4.0
    sizes = np.array([f.blobs[0, 2] for f in frames])
    # P(|N(0, 0.5)| > 0.5) = 0.3173
    assert np.mean(sizes != 4.0) == pytest.approx(0.3173, abs=0.015)
    assert set(np.unique(sizes)) <= {2.0, 3.0, 4.0, 5.0, 6.0}


def test_quantised_noisy_blobs_are_integers():
    params = SimParams(**{**QUIET, 'pixel_noise_size_exponent': 1.0, 'blob_size_noise': 0.5,
                          'pixel_noise_camera_spread': 0.2})
    sim, frames = run(params, fixed([[0.1, 0.05, 0.0], [0.3, 0.0, 0.5]]), 2.0)
    for f in frames:
        np.testing.assert_array_equal(f.blobs, np.round(f.blobs))


# ---------------------------------------------------------------- b. ghosts
def test_static_reflections_stay_at_their_pixels():
    params = SimParams(**{**QUIET, 'static_ghosts_mean': 3.0, 'pixel_noise_px': 0.0})
    cams = [down_camera(cid) for cid in range(1, 30)]
    counts = [len(static_ghost_pixels(0, c.camera_id, 3.0, 1024, 768)) for c in cams]
    cam = next(c for c, n in zip(cams, counts) if n == 2)
    sim, frames = run(params, fixed(np.zeros((0, 3))), 30.0, camera=cam)
    ghosts = np.round(sim.static_ghosts[:, :2])
    seen = np.zeros(len(ghosts))
    for f in frames:
        for row in f.blobs:   # every blob is one of the camera's two reflections
            d = np.abs(ghosts - row[:2]).sum(axis=1)
            assert d.min() == 0.0
            seen[np.argmin(d)] += 1
    np.testing.assert_allclose(seen / len(frames), 0.9, atol=0.02)
    assert seen.sum() <= sim.stats.ghosts_static <= seen.sum() + 2 * sim.in_flight
    # different cameras, different reflections; the same camera always the same
    np.testing.assert_array_equal(static_ghost_pixels(0, 5, 3.0, 1024, 768),
                                  static_ghost_pixels(0, 5, 3.0, 1024, 768))
    assert np.mean(counts) == pytest.approx(3.0, abs=0.8)


def test_world_ghost_is_seen_consistently_by_two_cameras():
    source = (0.2, -0.1, 0.0)
    params = SimParams(**{**QUIET, 'world_ghosts_m': (source,), 'pixel_noise_px': 0.0})
    for cam in (down_camera(1), down_camera(2, height=2.5, x=0.3)):
        sim, frames = run(params, fixed(np.zeros((0, 3))), 1.0, camera=cam)
        expected = np.round(cam.project(np.array([source]))[0])
        assert all(len(f.blobs) == 1 for f in frames)
        np.testing.assert_array_equal(frames[0].blobs[0, :2], expected)
        assert sim.stats.ghosts_world == len(frames) + sim.in_flight


def test_flashing_ghosts_and_misses_keep_their_rates_with_the_new_sources_on():
    params = SimParams(**{**QUIET, 'ghost_prob': 0.1, 'blob_miss_prob': 0.05,
                          'blob_size_noise': 0.5, 'static_ghosts_mean': 1.0})
    sim, frames = run(params, fixed([[0, 0, 0], [0.2, 0, 0], [0, 0.2, 0]]), 50.0)
    n = sim.stats.captured
    assert sim.stats.ghosts / n == pytest.approx(0.1, abs=0.015)
    assert sim.stats.blobs_missed / (3 * n) == pytest.approx(0.05, abs=0.008)


def test_parse_world_ghosts():
    assert parse_world_ghosts('') == ()
    assert parse_world_ghosts('1 2 3; 0.5,0,-1 ;') == ((1.0, 2.0, 3.0), (0.5, 0.0, -1.0))
    for bad in ('1 2', '1 2 x', '1 2 3 4', 'nan 0 0'):
        with pytest.raises(ValueError, match='world ghost #1'):
            parse_world_ghosts(bad)


# ---------------------------------------------------------------- c. occlusion
def _occluded_by_sampling(origin, point, centre, radius, bottom, top, n=4001):
    s = np.linspace(0.0, 1.0, n)[:, None]
    pts = origin + s * (point - origin)
    inside = ((pts[:, 0] - centre[0]) ** 2 + (pts[:, 1] - centre[1]) ** 2 < radius ** 2) \
        & (pts[:, 2] > bottom) & (pts[:, 2] < top)
    return bool(inside.any())


coord = st.floats(-4.0, 4.0, allow_nan=False)


@given(origin=st.tuples(coord, coord, st.floats(-1.0, 5.0)),
       point=st.tuples(coord, coord, st.floats(-1.0, 5.0)),
       radius=st.floats(0.1, 2.0), bottom=st.floats(-1.0, 1.0), height=st.floats(0.1, 3.0))
@settings(max_examples=300)
def test_occlusion_matches_sampling_the_segment(origin, point, radius, bottom, height):
    origin, point = np.array(origin), np.array(point)
    top = bottom + height
    exact = bool(occluded_by_cylinder(origin, point[None], (0.3, -0.2), radius, bottom, top)[0])
    sampled = _occluded_by_sampling(origin, point, (0.3, -0.2), radius, bottom, top)
    if exact != sampled:
        # only a segment that grazes the surface may differ: shrinking / growing the
        # cylinder by 1 % settles it the analytic way
        assert _occluded_by_sampling(origin, point, (0.3, -0.2), radius * 1.01,
                                     bottom - 0.01, top + 0.01) != \
            _occluded_by_sampling(origin, point, (0.3, -0.2), radius * 0.99,
                                  bottom + 0.01, top - 0.01)


def test_occlusion_cases():
    centre, r, bottom, top = (0.0, 0.0), 1.5, 0.0, 1.0
    cam = np.array([3.0, 0.0, 1.5])
    behind = np.array([[-2.0, 0.0, 0.3]])       # across the mandrel, below its top
    beside = np.array([[2.0, 0.5, 0.3]])        # same side as the camera
    inside = np.array([[0.0, 0.0, 0.5]])
    assert occluded_by_cylinder(cam, behind, centre, r, bottom, top)[0]
    assert not occluded_by_cylinder(cam, beside, centre, r, bottom, top)[0]
    assert occluded_by_cylinder(cam, inside, centre, r, bottom, top)[0]
    high = np.array([0.0, 0.0, 5.0])            # right above the axis, above the top
    assert not occluded_by_cylinder(high, beside, centre, r, bottom, top)[0]
    assert not occluded_by_cylinder(high, np.array([[0.0, 0.0, 1.0]]), centre, r, bottom,
                                    top)[0]     # a point on the top surface is seen
    assert not occluded_by_cylinder(cam, behind, centre, 0.0, bottom, top)[0]   # off


def test_a_camera_across_the_mandrel_loses_the_markers_behind_it():
    pos = np.array([2.6, 0.0, 1.2])
    cam = PinholeCamera(1, pos, rotation_look_at(pos, [-2.0, 0.0, 0.3], [0, 1, 0]), FX, FY)
    markers = [[-2.0, 0.0, 0.3], [-2.0, 0.2, 0.3], [-2.0, 0.0, 1.3]]   # the last is above
    params = SimParams(**{**QUIET, 'mandrel_radius_m': 1.5})
    sim, frames = run(params, fixed(markers), 1.0, camera=cam)
    assert all(len(f.blobs) == 1 for f in frames)
    assert sim.stats.blobs_occluded == 2 * (len(frames) + sim.in_flight)
    open_params = SimParams(**QUIET)
    assert all(len(f.blobs) == 3 for f in run(open_params, fixed(markers), 1.0, camera=cam)[1])


# ---------------------------------------------------------------- e. loss bursts
def _runs(mask):
    edges = np.flatnonzero(np.diff(np.concatenate([[0], mask.astype(int), [0]])))
    return edges[1::2] - edges[::2]


def test_burst_loss_fraction_and_burst_length():
    loss = BurstLoss(3, 1, fraction=0.05, mean_burst_frames=50.0)
    mask = np.array([loss.lost(k) for k in range(400 * BLOCK_FRAMES // 4)])
    assert mask.mean() == pytest.approx(0.05, abs=0.01)
    runs = _runs(mask)
    assert runs.mean() == pytest.approx(50.0, rel=0.12)
    assert len(runs) > 100


@given(seed=st.integers(0, 2**31 - 1), fraction=st.floats(0.001, 0.9),
       mean=st.floats(1.0, 200.0), ks=st.lists(st.integers(0, 10**9), min_size=1,
                                               max_size=30))
@settings(max_examples=60)
def test_burst_loss_is_a_function_of_the_frame_index(seed, fraction, mean, ks):
    a = BurstLoss(seed, 2, fraction, mean)
    forward = {k: a.lost(k) for k in sorted(ks)}
    b = BurstLoss(seed, 2, fraction, mean)
    assert all(b.lost(k) == forward[k] for k in reversed(ks))


def test_loss_bursts_in_the_simulated_camera():
    params = SimParams(**{**QUIET, 'burst_loss_fraction': 0.2, 'burst_loss_mean_s': 0.5})
    sim, frames = run(params, fixed([[0, 0, 0]]), 150.0, seed=4)
    assert sim.stats.lost_burst / sim.stats.captured == pytest.approx(0.2, abs=0.05)
    gaps = np.diff([f.index for f in frames]) - 1
    gaps = gaps[gaps > 0]
    assert gaps.mean() * 0.01 == pytest.approx(0.5, rel=0.25)   # mean burst 0.5 s


# ---------------------------------------------------------------- d. late bursts, offsets
def test_late_bursts_deliver_held_frames_together_and_lose_none():
    params = SimParams(**{**QUIET, 'late_burst_rate_hz': 1.0, 'late_burst_mean_s': 0.05})
    sim, frames = run(params, fixed([[0, 0, 0]]), 100.0, seed=5)
    arrival = np.array([f.arrival_time for f in frames])
    capture = np.array([f.capture_time for f in frames])
    assert (np.diff(arrival) >= 0).all()
    assert len(frames) + sim.in_flight == sim.stats.captured       # nothing lost
    assert sim.stats.held_late / sim.stats.captured == pytest.approx(0.05, abs=0.015)
    late = arrival - capture > 0.0105
    runs = _runs(late)
    assert len(runs) == pytest.approx(100, abs=30)                # 1 Hz for 100 s
    assert runs.max() > 5                                         # several frames at once
    # a held run arrives together: equal arrival times inside each run
    same = np.diff(arrival)[late[1:] & late[:-1]]
    assert np.mean(same == 0.0) > 0.8
    assert (arrival - capture).max() <= SUPERVISION_TIMEOUT_S + 0.011


def test_late_bursts_are_reproducible_and_bounded():
    a = LateBursts(1, 3, 1.0, 0.5, 0.01, lambda k: 0.01 * k)
    b = LateBursts(1, 3, 1.0, 0.5, 0.01, lambda k: 0.01 * k)
    ks = list(range(0, 3 * BLOCK_FRAMES, 7))
    ra = [a.release_time(k) for k in ks]
    assert ra == [b.release_time(k) for k in reversed(ks)][::-1]
    held = [(k, r) for k, r in zip(ks, ra) if r > -math.inf]
    assert held and all(0.0 < r - 0.01 * k <= SUPERVISION_TIMEOUT_S for k, r in held)


def test_stamp_offsets_drift_and_jitter_are_kept():
    params = SimParams(**{**QUIET, 'clock_offset_s': 0.004, 'drift_ppm': 100.0,
                          'latency_jitter_s': 0.002})
    sim, frames = run(params, fixed([[0, 0, 0]]), 30.0)
    err = np.array([f.stamp - f.capture_time for f in frames])
    assert err.mean() == pytest.approx(0.004, abs=3e-4)
    assert err.std() == pytest.approx(0.002, rel=0.1)
    capture = np.array([f.capture_time for f in frames])
    np.testing.assert_allclose(np.diff(capture), 0.01 * (1 + 100e-6), atol=1e-9)


# ---------------------------------------------------------------- f. camera events
def test_parse_camera_events_and_errors():
    events = parse_camera_events('3 die 20; 5 freeze 12 4;7 disconnect 30 2.5 ; ')
    assert events == (CameraEvent(3, 'die', 20.0), CameraEvent(5, 'freeze', 12.0, 4.0),
                      CameraEvent(7, 'disconnect', 30.0, 2.5))
    assert parse_camera_events('') == ()
    for bad, message in (('3 explode 1', 'not one of'), ('3 die', 'expected'),
                         ('x die 1', 'integer'), ('3 die 1 2', 'no duration'),
                         ('3 disconnect 1', 'needs a duration'), ('3 stall -1 2', '>= 0'),
                         ('3 stall 1 0', '> 0'), ('0 die 1', '1..99'),
                         ('3 stall 1 nan', 'finite')):
        with pytest.raises(ValueError, match=message):
            parse_camera_events(f'1 die 5; {bad}')


def test_a_dead_camera_stops_for_good():
    events = parse_camera_events('1 die 2.0; 2 die 1.0')
    params = SimParams(**{**QUIET, 'camera_events': events})
    sim, frames = run(params, fixed([[0, 0, 0]]), 1e6, seed=1)
    assert max(f.capture_time for f in frames) < 2.0
    assert len(frames) == pytest.approx(200, abs=1)
    assert sim.connection(1.99) == 'streaming' and sim.connection(2.0) == 'disconnected'


def test_a_frozen_camera_repeats_its_last_blobs_at_its_rate():
    events = parse_camera_events('1 freeze 1.0 1.0')
    params = SimParams(**{**QUIET, 'camera_events': events, 'pixel_noise_px': 2.0})
    sim, frames = run(params, fixed([[0, 0, 0], [0.2, 0.1, 0]]), 3.0, seed=2)
    before = [f for f in frames if f.capture_time < 1.0 - 1e-9]
    during = [f for f in frames if 1.0 - 1e-9 <= f.capture_time < 2.0 - 1e-9]
    after = [f for f in frames if f.capture_time >= 2.0 - 1e-9]
    assert len(during) == 100 and sim.stats.frozen == 100
    for f in during:
        np.testing.assert_array_equal(f.blobs, before[-1].blobs)
    assert len({f.blobs.tobytes() for f in after}) > 50            # moving again
    assert sim.connection(1.5) == 'streaming'


def test_a_stalled_camera_is_connected_but_silent():
    events = parse_camera_events('1 stall 1.0 0.5')
    params = SimParams(**{**QUIET, 'camera_events': events})
    sim, frames = run(params, fixed([[0, 0, 0]]), 3.0)
    captures = np.array([f.capture_time for f in frames])
    assert not ((captures >= 1.0 - 1e-9) & (captures < 1.5 - 1e-9)).any()
    assert captures[captures < 1.0].size == 100 and captures[captures >= 1.5 - 1e-9].size > 140
    assert sim.stats.event_suppressed == 50
    assert sim.connection(1.2) == 'streaming'


def test_a_disconnected_camera_loses_in_flight_frames_and_reconnects_with_a_new_phase():
    events = parse_camera_events('1 disconnect 1.005 2.0')
    params = SimParams(**{**QUIET, 'camera_events': events, 'phase_s': 0.002,
                          'wake_delay_s': 0.08})
    sim, frames = run(params, fixed([[0, 0, 0]]), 5.0, seed=6)
    captures = np.array([f.capture_time for f in frames])
    # the frame captured at 1.002 s was in flight (arrives at 1.012 s): lost with the link
    assert captures[captures < 1.1].max() == pytest.approx(0.992)
    assert sim.stats.lost_link == 1
    resumed = captures[captures > 1.1]
    assert resumed[0] >= 3.005 + 0.08 - 1e-9 and resumed[0] < 3.005 + 0.08 + 0.01
    old_phase = 0.002
    new_phase = (resumed[0] - 3.085) % 0.01
    assert new_phase != pytest.approx(old_phase, abs=1e-6)
    np.testing.assert_allclose(np.diff(resumed), 0.01, atol=1e-9)
    assert [sim.connection(t) for t in (0.5, 2.0, 3.05, 3.2)] == \
        ['streaming', 'disconnected', 'configuring', 'streaming']
    indices = [f.index for f in frames]
    assert indices == sorted(indices)


def test_overlapping_events_and_the_timeline():
    events = parse_camera_events('1 disconnect 1 3; 1 disconnect 2 0.5; 1 freeze 5 1; '
                                 '1 die 8; 1 stall 9 1; 2 die 0')
    tl = EventTimeline(events, 1, t0=10.0)
    assert tl.reconnects() == [14.0]            # the inner end (12.5) is inside the outer one
    assert tl.active(11.5).kind == 'disconnect' and tl.active(15.5).kind == 'freeze'
    assert tl.active(19.5).kind == 'die' and tl.active(10.5) is None
    assert tl.link_lost_between(10.9, 11.0) and not tl.link_lost_between(11.0, 11.9)


events_strategy = st.lists(
    st.tuples(st.sampled_from(('freeze', 'stall', 'disconnect')), st.floats(0.0, 3.0),
              st.floats(0.05, 1.5)), max_size=3)


@given(events=events_strategy, steps=st.lists(st.floats(0.001, 0.2), min_size=5,
                                               max_size=40))
@settings(max_examples=25, deadline=None)
# found: a stall skipped past a freeze that started inside it when polled once
@example(events=[('freeze', 1.5, 1.0), ('stall', 1.0, 1.0)], steps=[0.125] * 5)
def test_everything_on_is_reproducible_and_independent_of_polling(events, steps):
    schedule = tuple(CameraEvent(1, kind, start, duration) for kind, start, duration in events)
    params = SimParams(camera_events=schedule, ghost_prob=0.05, blob_miss_prob=0.05,
                       burst_loss_fraction=0.05, late_burst_rate_hz=1.0,
                       world_ghosts_m=((0.1, 0.1, 0.0),), static_ghosts_mean=1.0)
    truth = fixed([[0, 0, 0], [0.2, 0, 0], [0, 0.2, 0]])
    cam = down_camera(height=3.0, x=2.0)   # beside the default mandrel, not above it
    one = SimulatedWiimote(cam, truth, params, seed=11).frames_until(3.0)
    sim = SimulatedWiimote(cam, truth, params, seed=11)
    many, t, i = [], 0.0, 0
    while t < 3.0:
        t = min(3.0, t + steps[i % len(steps)])
        i += 1
        many += sim.frames_until(t)
    assert [(f.index, f.stamp, f.arrival_time) for f in one] == \
        [(f.index, f.stamp, f.arrival_time) for f in many]
    for f, g in zip(one, many):
        np.testing.assert_array_equal(f.blobs, g.blobs)


# ---------------------------------------------------------------- defaults, validation
def test_the_sources_shipped_off_are_off_by_default_and_have_a_realistic_value():
    d = SimParams()
    assert all(getattr(d, name) == 0.0 for name in REALISTIC)
    assert all(v > 0.0 for v in REALISTIC.values())


def test_default_rig_with_every_realistic_default(site):
    """The default rig's camera 1 over one lap with every realistic value: every source acts."""
    truth = ScriptedTruth(site.route, site.markers)
    sim = SimulatedWiimote(site.camera(1), truth, SimParams(**REALISTIC), seed=5)
    frames = sim.frames_until(site.route.lap_period)
    full = [f for f in frames if len(f.blobs) >= 3]
    assert 2.0 < len(full) * 0.01 < 4.5
    assert sim.stats.captured > 1700


@pytest.mark.parametrize('bad', [
    dict(pixel_noise_camera_spread=-0.1), dict(pixel_noise_size_exponent=math.nan),
    dict(pixel_noise_ref_size=0.0), dict(blob_size_noise=20.0), dict(static_ghosts_mean=-1.0),
    dict(static_ghost_visible_prob=1.5), dict(world_ghosts_m=((1.0, 2.0),)),
    dict(world_ghosts_m=((1.0, 2.0, math.inf),)), dict(mandrel_radius_m=-1.0),
    dict(mandrel_top_m=-0.5), dict(mandrel_centre_xy=(0.0,)), dict(burst_loss_fraction=1.2),
    dict(burst_loss_mean_s=0.0), dict(late_burst_rate_hz=-1.0), dict(late_burst_mean_s=20.0),
    dict(camera_events=('1 die 3',)),
])
def test_bad_realism_params_raise(bad):
    with pytest.raises(ValueError, match=next(iter(bad))):
        SimParams(**bad)


def test_render_blobs_spawns_its_own_aux_stream():
    cam = down_camera()
    params = SimParams(**{**QUIET, 'blob_size_noise': 0.5, 'pixel_noise_px': 0.0})
    markers = np.array([[0.0, 0.0, 1.0]])
    a = render_blobs(cam, markers, params, np.random.default_rng(1))
    b = render_blobs(cam, markers, params, np.random.default_rng(1))
    np.testing.assert_array_equal(a, b)
