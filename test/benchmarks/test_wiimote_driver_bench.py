"""Cost of one simulated frame, of decoding one 0x33 report and of one hid poll."""

import numpy as np

from wiimote_driver import hid_protocol as hp
from wiimote_driver.fake_wiimote import FakeWiimote
from wiimote_driver.hid_backend import HidWiimote
from wiimote_driver.sim_backend import ScriptedTruth, SimulatedWiimote


def test_benchmark_sim_one_second_of_frames(benchmark, site):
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


def test_benchmark_decode_ir_report(benchmark):
    report = hp.encode_ir_report([[100, 200, 3], [900, 700, 2], [512, 384, 15]])
    decoded = benchmark(hp.decode_input_report, report)
    assert len(decoded.blobs) == 3


def test_benchmark_hid_poll_one_frame(benchmark):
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
