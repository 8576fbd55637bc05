"""Cost of one simulated frame, of decoding one 0x33 report and of one hid poll.

Targets are ratios to a reference timed in the same process (test/benchmarks/conftest.py):

* 100 simulated frames of camera 1 against ``plain_frames``: for each frame the markers on
  the circle at its capture time, projected through the camera's P, blob sizes from the
  depth, Gaussian noise, rounding, clipping and a random slot order, in plain numpy. The
  simulator adds its clock (phase, drift, latency), the realism sources (misses,
  occlusion by the mandrel, ghosts, size noise, dropouts) and the frame bookkeeping;
* decoding a report and one hid poll (emulator + decode) against ``plain_decode``: the
  same bit arithmetic on the 12 IR bytes in a plain Python loop, returning tuples.

Measured by ``make bench`` on this 2-core VM, four runs at load average 1.5-2.6 (lowest -
highest ratio), and the targets, about 1.5 x the highest (docs/performance.md, "make bench"):

* simulator / plain numpy frames: 6.90 - 7.40 (target 11); 100 frames 33.5-40.6 ms against
  4.8-5.5 ms;
* decode_input_report / plain Python decode: 3.84 - 3.96 (target 6); 4.7-5.6 us against 1.2-1.4 us;
* hid poll / plain Python decode: 37.3 - 38.9 (target 58); 52-53 us against 1.4 us.
"""

import math

import numpy as np

from wiimote_driver import hid_protocol as hp
from wiimote_driver.fake_wiimote import FakeWiimote
from wiimote_driver.hid_backend import HidWiimote
from wiimote_driver.sim_backend import ScriptedTruth, SimulatedWiimote

SIM_TARGET = 11.0
DECODE_TARGET = 6.0
POLL_TARGET = 58.0
REPORT = hp.encode_ir_report([[100, 200, 3], [900, 700, 2], [512, 384, 15]])


def plain_decode(report: bytes = REPORT) -> list[tuple[float, float, float]]:
    """The 12 IR bytes of a 0x33 report -> (x, y, size) of the non-empty slots."""
    rows = []
    for i in range(6, 18, 3):
        b0, b1, b2 = report[i], report[i + 1], report[i + 2]
        if b0 != 0xFF or b1 != 0xFF or b2 != 0xFF:
            rows.append((float(b0 | (b2 & 0x30) << 4), float(b1 | (b2 & 0xC0) << 2),
                         float(b2 & 0x0F)))
    return rows


def plain_frames(site, camera_id: int, t_end: float, rng: np.random.Generator):
    """The plain numpy render of camera ``camera_id``'s 100 Hz frames up to ``t_end``."""
    cam, route = site.camera(camera_id), site.route
    p = cam.projection_matrix
    body = site.markers.body_points
    limit = np.array([cam.width - 1.0, cam.height - 1.0])

    def render():
        frames = []
        for k in range(int(round(t_end * 100)) + 1):
            phi = route.start_azimuth + route.angular_rate * 0.01 * k
            yaw = phi + 0.5 * math.pi
            c, s = math.cos(yaw), math.sin(yaw)
            rot = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
            world = body @ rot.T + [route.centre_x + route.radius * math.cos(phi),
                                    route.centre_y + route.radius * math.sin(phi),
                                    route.height]
            uvw = p @ np.column_stack([world, np.ones(3)]).T
            uv = (uvw[:2] / uvw[2]).T + rng.normal(0.0, 0.5, (3, 2))
            sizes = np.clip(np.round(6.0 / uvw[2]), 1.0, 15.0)
            blobs = np.column_stack([np.clip(np.round(uv), 0.0, limit), sizes])
            frames.append(blobs[rng.permutation(3)])
        return frames
    return render


def test_benchmark_sim_one_second_of_frames(benchmark, ratio, site):
    """100 frames of camera 1 while it sees the winder (3 blobs each)."""
    truth = ScriptedTruth(site.route, site.markers)
    state = {'t': 0.0, 'sim': SimulatedWiimote(site.camera(1), truth, seed=1)}

    def one_second():
        state['t'] += 1.0
        if state['t'] > 1.0:        # stay in the part of the lap camera 1 sees
            state['t'] = 1.0
            state['sim'] = SimulatedWiimote(site.camera(1), truth, seed=1)
        return state['sim'].frames_until(state['t'])

    frames = benchmark(one_second)
    assert len(frames) >= 95
    reference = plain_frames(site, 1, 1.0, np.random.default_rng(1))
    assert len(reference()) == 101
    ratio(one_second, reference, SIM_TARGET, label='simulator / plain numpy frames',
          rounds=30)


def test_benchmark_decode_ir_report(benchmark, ratio):
    decoded = benchmark(hp.decode_input_report, REPORT)
    assert len(decoded.blobs) == 3
    assert np.array_equal(decoded.blobs, plain_decode())
    ratio(lambda: hp.decode_input_report(REPORT), plain_decode, DECODE_TARGET,
          label='decode_input_report / plain Python decode')


def test_benchmark_hid_poll_one_frame(benchmark, ratio):
    clock = [0.0]
    fake = FakeWiimote(lambda t: np.array([[100.0, 200.0, 3.0]]), clock=lambda: clock[0])
    hid = HidWiimote(1, fake)
    for i in range(100):
        clock[0] = i * 0.005
        hid.frames_until(clock[0])
    assert hid.state == 'streaming'

    def poll():
        clock[0] += 0.01
        return hid.frames_until(clock[0])

    frames = benchmark(poll)
    assert len(frames) == 1
    ratio(poll, plain_decode, POLL_TARGET, label='hid poll / plain Python decode')
