"""Parameter tables of the wiimote_driver node and of the multi-driver host (ROS-free).

The nodes declare these rows (``lsvls_ros.params``); the simulations resolve the same
params files against them (``lsvls_core.params``). Units in each row.
"""

from __future__ import annotations

from dataclasses import replace

from lsvls_core.camera import WIIMOTE_RATE_HZ
from lsvls_core.params import ParamSpec, RIG_FILE
from wiimote_driver.hid_protocol import SENSITIVITY_BLOCKS
from wiimote_driver.sim_backend import REALISTIC, SimParams
from wiimote_driver.sim_faults import parse_camera_events, parse_world_ghosts

_D = SimParams()

DRIVER_SPECS = (
    ParamSpec('camera_id', 1, 'id of this camera in the rig file (namespace camera_NN)',
              minimum=1, maximum=99, read_only=True),
    RIG_FILE,
    ParamSpec('truth_rig_file', '', "sim: rig file whose camera model renders the blobs (the "
              "true rig); '' = rig_file. camera_info and everything else use rig_file",
              read_only=True),
    ParamSpec('backend', 'sim', 'frame source', choices=('sim', 'hid'), read_only=True),
    ParamSpec('start_enabled', True, 'start awake (false: wait for enable=true)',
              read_only=True),
    ParamSpec('poll_rate_hz', 250.0, 'rate of the timer that collects due frames', 'Hz',
              minimum=10.0, maximum=2000.0, read_only=True),
    ParamSpec('diagnostics_period_s', 1.0, 'period of /diagnostics and of the rate window',
              's', minimum=0.1, maximum=60.0, read_only=True),
    ParamSpec('rate_hz', WIIMOTE_RATE_HZ, 'nominal camera frame rate (paper: 100 Hz)', 'Hz',
              minimum=1.0, maximum=1000.0, read_only=True),
    ParamSpec('nominal_latency_s', _D.latency_mean_s,
              'latency subtracted from the receipt time to estimate the capture time', 's',
              minimum=0.0, maximum=1.0, read_only=True),
    # ---- sim backend
    ParamSpec('truth_source', 'scripted',
              'sim: scripted = circular motion along the rig route; topic = '
              '/winder/ground_truth', choices=('scripted', 'topic'), read_only=True),
    ParamSpec('scripted_epoch_s', 0.0, 'sim scripted: time at which the winder is at the '
              'route start azimuth', 's', read_only=True),
    ParamSpec('truth_max_extrapolation_s', 0.1, 'sim topic: longest extrapolation past '
              'the newest ground-truth sample', 's', minimum=0.0, maximum=5.0, read_only=True),
    ParamSpec('seed', 0, 'sim: base random seed (streams are seeded with seed and camera id)',
              minimum=0, maximum=2**31 - 1, read_only=True),
    ParamSpec('pixel_noise_px', _D.pixel_noise_px, 'sim: std of the pixel noise of a blob of '
              'size pixel_noise_ref_size', 'px', minimum=0.0, maximum=100.0, read_only=True),
    ParamSpec('pixel_noise_camera_spread', _D.pixel_noise_camera_spread,
              'sim: log-std of the per-camera noise factor exp(N(0, spread)); 0 = off', '-',
              minimum=0.0, maximum=5.0, read_only=True),
    ParamSpec('pixel_noise_size_exponent', _D.pixel_noise_size_exponent,
              'sim: noise ~ (ref_size / blob size) ** exponent; 0 = off', '-', minimum=0.0,
              maximum=5.0, read_only=True),
    ParamSpec('pixel_noise_ref_size', _D.pixel_noise_ref_size,
              'sim: blob size at which the noise is pixel_noise_px', '-', minimum=0.5,
              maximum=15.0, read_only=True),
    ParamSpec('quantize', True, 'sim: round to integer pixels like the Wiimote',
              read_only=True),
    ParamSpec('blob_size_at_1m', _D.blob_size_at_1m, 'sim: blob size at 1 m depth '
              '(size = this / depth, 1..15)', '-', minimum=0.0, maximum=1000.0,
              read_only=True),
    ParamSpec('blob_size_noise', _D.blob_size_noise, 'sim: std of the blob size noise before '
              'rounding; 0 = off', '-', minimum=0.0, maximum=15.0, read_only=True),
    ParamSpec('blob_miss_prob', _D.blob_miss_prob, 'sim: probability a visible marker is '
              'missed in a frame', '-', minimum=0.0, maximum=1.0, read_only=True),
    ParamSpec('ghost_prob', _D.ghost_prob, 'sim: probability of a flashing ghost blob per '
              'frame', '-', minimum=0.0, maximum=1.0, read_only=True),
    ParamSpec('static_ghosts_mean', _D.static_ghosts_mean, 'sim: mean (Poisson) number of '
              'static reflections per camera; 0 = off', '-', minimum=0.0, maximum=20.0,
              read_only=True),
    ParamSpec('static_ghost_visible_prob', _D.static_ghost_visible_prob,
              'sim: probability a static reflection shows in a frame', '-', minimum=0.0,
              maximum=1.0, read_only=True),
    ParamSpec('world_ghosts_m', '', "sim: fixed IR sources in the world, 'x y z; x y z' (m); "
              "'' = none", 'm', read_only=True),
    ParamSpec('mandrel_radius_m', _D.mandrel_radius_m, 'sim: radius of the mandrel cylinder '
              'about the route centre that hides markers behind it; 0 = off', 'm',
              minimum=0.0, maximum=100.0, read_only=True),
    ParamSpec('mandrel_bottom_m', _D.mandrel_bottom_m, 'sim: world z of the mandrel bottom',
              'm', minimum=-100.0, maximum=100.0, read_only=True),
    ParamSpec('mandrel_top_m', _D.mandrel_top_m, 'sim: world z of the mandrel top', 'm',
              minimum=-100.0, maximum=100.0, read_only=True),
    ParamSpec('dropout_prob', _D.dropout_prob, 'sim: probability a frame is lost', '-',
              minimum=0.0, maximum=1.0, read_only=True),
    ParamSpec('burst_loss_fraction', _D.burst_loss_fraction, 'sim: long-run fraction of '
              'frames lost in bursts (Gilbert-Elliott); 0 = off', '-', minimum=0.0,
              maximum=1.0, read_only=True),
    ParamSpec('burst_loss_mean_s', _D.burst_loss_mean_s, 'sim: mean length of a loss burst',
              's', minimum=0.001, maximum=1000.0, read_only=True),
    ParamSpec('late_burst_rate_hz', _D.late_burst_rate_hz, 'sim: rate of link stalls whose '
              'frames arrive together, late; 0 = off', 'Hz', minimum=0.0, maximum=100.0,
              read_only=True),
    ParamSpec('late_burst_mean_s', _D.late_burst_mean_s, 'sim: mean stall length '
              '(exponential, at most 2 s)', 's', minimum=0.0, maximum=10.0, read_only=True),
    ParamSpec('latency_mean_s', _D.latency_mean_s, 'sim: mean transport latency', 's',
              minimum=0.0, maximum=1.0, read_only=True),
    ParamSpec('latency_jitter_s', _D.latency_jitter_s, 'sim: std of the latency', 's',
              minimum=0.0, maximum=1.0, read_only=True),
    ParamSpec('wake_delay_s', _D.wake_delay_s, 'sim: enable command -> earliest capture', 's',
              minimum=0.0, maximum=10.0, read_only=True),
    ParamSpec('shuffle_blobs', True, 'sim: random slot order per frame', read_only=True),
    ParamSpec('clock_random', True, 'sim: draw phase, drift and offset from the seed '
              '(false: use clock_phase_s, clock_drift_ppm, clock_offset_s)', read_only=True),
    ParamSpec('clock_phase_s', 0.0, 'sim: capture time of frame 0 after node start', 's',
              minimum=0.0, maximum=1.0, read_only=True),
    ParamSpec('clock_drift_ppm', 0.0, 'sim: camera clock rate error', 'ppm',
              minimum=-1000.0, maximum=1000.0, read_only=True),
    ParamSpec('clock_offset_s', 0.0, 'sim: constant error of the stamps', 's',
              minimum=-1.0, maximum=1.0, read_only=True),
    ParamSpec('clock_drift_sigma_ppm', _D.drift_sigma_ppm, 'sim: spread of the seeded drift',
              'ppm', minimum=0.0, maximum=1000.0, read_only=True),
    ParamSpec('clock_offset_sigma_s', _D.clock_offset_sigma_s,
              'sim: spread of the seeded stamp offset', 's', minimum=0.0, maximum=1.0,
              read_only=True),
    ParamSpec('camera_events', '', "sim: scheduled failures 'ID KIND START_S [DURATION_S]; "
              "...', KIND die|freeze|stall|disconnect, times after driver start; '' = none",
              read_only=True),
    # ---- hid backend
    ParamSpec('hid_device', '', "hid: '/dev/hidrawN', '' = first Wiimote found, 'fake' = "
              'emulated Wiimote fed by the sim model', read_only=True),
    ParamSpec('hid_sensitivity', 3, 'hid: IR sensitivity level (1-5 Wii levels, 6 = max)',
              minimum=min(SENSITIVITY_BLOCKS), maximum=max(SENSITIVITY_BLOCKS),
              read_only=True),
    ParamSpec('hid_ack_timeout_s', 0.1, 'hid: wait for each acknowledgement', 's',
              minimum=0.005, maximum=5.0, read_only=True),
    ParamSpec('hid_max_retries', 3, 'hid: re-sends of an unacknowledged step', minimum=0,
              maximum=100, read_only=True),
    ParamSpec('hid_reconnect_interval_s', 1.0, 'hid: between attempts to reopen the device',
              's', minimum=0.01, maximum=60.0, read_only=True),
)

# the sources shipped off name their realistic value
DRIVER_SPECS = tuple(
    replace(s, description=f'{s.description} (off: 0; realistic: {REALISTIC[s.name]})')
    if s.name in REALISTIC else s for s in DRIVER_SPECS)

MULTI_DRIVER_SPECS = (
    ParamSpec('camera_ids', [0], 'cameras to run; [] or [0] = every camera of the rig',
              read_only=True),
    RIG_FILE,
    ParamSpec('poll_rate_hz', 250.0, 'rate of the shared timer that collects due frames',
              'Hz', minimum=10.0, maximum=2000.0, read_only=True),
)


def sim_params(p: dict, mandrel_centre_xy: tuple[float, float] = (0.0, 0.0)) -> SimParams:
    """The simulated camera model (``SimParams``) of the driver's parameter values ``p``;
    ``mandrel_centre_xy`` (m) from the rig's route. Raises ValueError naming the parameter.
    """
    rand = p['clock_random']
    if not rand and p['clock_phase_s'] >= 1.0 / p['rate_hz']:
        raise ValueError("parameter 'clock_phase_s': must be "
                         f'below one frame period ({1.0 / p["rate_hz"]} s)')
    parsed = {}
    for name, parse in (('camera_events', parse_camera_events),
                        ('world_ghosts_m', parse_world_ghosts)):
        try:
            parsed[name] = parse(p[name])
        except ValueError as exc:
            raise ValueError(f'parameter {name!r}: {exc}') from None
    if p['mandrel_top_m'] < p['mandrel_bottom_m']:
        raise ValueError(f"parameter 'mandrel_top_m': {p['mandrel_top_m']} is below "
                         f"mandrel_bottom_m {p['mandrel_bottom_m']}")
    return SimParams(
        rate_hz=p['rate_hz'],
        phase_s=None if rand else p['clock_phase_s'],
        drift_ppm=None if rand else p['clock_drift_ppm'],
        drift_sigma_ppm=p['clock_drift_sigma_ppm'],
        clock_offset_s=None if rand else p['clock_offset_s'],
        clock_offset_sigma_s=p['clock_offset_sigma_s'],
        pixel_noise_px=p['pixel_noise_px'], quantize=p['quantize'],
        blob_size_at_1m=p['blob_size_at_1m'], blob_miss_prob=p['blob_miss_prob'],
        ghost_prob=p['ghost_prob'], dropout_prob=p['dropout_prob'],
        latency_mean_s=p['latency_mean_s'], latency_jitter_s=p['latency_jitter_s'],
        nominal_latency_s=p['nominal_latency_s'], wake_delay_s=p['wake_delay_s'],
        shuffle_blobs=p['shuffle_blobs'], max_catch_up_s=1.0,
        pixel_noise_camera_spread=p['pixel_noise_camera_spread'],
        pixel_noise_size_exponent=p['pixel_noise_size_exponent'],
        pixel_noise_ref_size=p['pixel_noise_ref_size'],
        blob_size_noise=p['blob_size_noise'], static_ghosts_mean=p['static_ghosts_mean'],
        static_ghost_visible_prob=p['static_ghost_visible_prob'],
        world_ghosts_m=parsed['world_ghosts_m'], mandrel_radius_m=p['mandrel_radius_m'],
        mandrel_centre_xy=mandrel_centre_xy, mandrel_bottom_m=p['mandrel_bottom_m'],
        mandrel_top_m=p['mandrel_top_m'], burst_loss_fraction=p['burst_loss_fraction'],
        burst_loss_mean_s=p['burst_loss_mean_s'],
        late_burst_rate_hz=p['late_burst_rate_hz'],
        late_burst_mean_s=p['late_burst_mean_s'], camera_events=parsed['camera_events'])

