"""Driver parameters of the realism sources: the shipped file, validation, the true rig."""

import math
from pathlib import Path

import numpy as np
import pytest
from rclpy.context import Context
from rclpy.parameter import Parameter
import yaml

from lsvls_core.paths import default_rig_file
from lsvls_core.rig import load_site, site_to_dict
from lsvls_ros.params import ParameterError
from wiimote_driver.driver_node import WiimoteDriverNode
from wiimote_driver.params import DRIVER_SPECS
from wiimote_driver.sim_backend import REALISTIC, SimParams

ROOT = Path(__file__).resolve().parents[2]


def test_the_realism_sources_ship_off_and_name_their_realistic_value():
    specs = {s.name: s for s in DRIVER_SPECS}
    for name, value in REALISTIC.items():
        assert specs[name].default == getattr(SimParams(), name) == 0.0, name
        assert f'realistic: {value}' in specs[name].description, name


def make_node(**params):
    context = Context()
    import rclpy
    rclpy.init(context=context)
    overrides = [Parameter(k, value=v) for k, v in params.items()]
    try:
        return WiimoteDriverNode(namespace='/camera_01', parameter_overrides=overrides,
                                 own_poll_timer=False, context=context), context
    except Exception:
        rclpy.shutdown(context=context)
        raise


def close(node, context):
    import rclpy
    node.destroy_node()
    rclpy.shutdown(context=context)


@pytest.mark.parametrize('params, message', [
    ({'camera_events': '1 explode 3'}, "'camera_events': camera event #1"),
    ({'camera_events': '1 disconnect 3'}, 'needs a duration'),
    ({'world_ghosts_m': '1 2'}, "'world_ghosts_m': world ghost #1"),
    ({'mandrel_top_m': -1.0}, "'mandrel_top_m'"),
    ({'burst_loss_fraction': 1.5}, "'burst_loss_fraction'"),
    ({'pixel_noise_size_exponent': math.nan}, "'pixel_noise_size_exponent'"),
    ({'truth_rig_file': '/nonexistent/rig.yaml'}, "'truth_rig_file'"),
])
def test_malformed_realism_parameters_name_themselves(params, message):
    with pytest.raises(ParameterError, match=message):
        make_node(camera_id=1, **params)


def test_the_true_rig_renders_and_the_rig_file_describes(tmp_path):
    site = load_site(default_rig_file())
    data = site_to_dict(site)
    for cam in data['lsvls_rig']['cameras']:
        if cam['id'] == 1:
            cam['position'][0] += 0.05          # mounted 5 cm off
            cam['fx'] *= 1.02                   # and a 2 % focal length error
    truth_file = tmp_path / 'true_rig.yaml'
    truth_file.write_text(yaml.safe_dump(data))
    node, context = make_node(camera_id=1, truth_rig_file=str(truth_file), dropout_prob=0.0)
    try:
        assert node.backend.camera is node.render_camera
        np.testing.assert_allclose(node.camera.position, site.camera(1).position)
        np.testing.assert_allclose(node.render_camera.position[0],
                                   site.camera(1).position[0] + 0.05, atol=1e-6)
        assert node.render_camera.fx == pytest.approx(site.camera(1).fx * 1.02, rel=1e-5)
        # the winder where camera 1 looks: frames follow the true camera, not the rig file
        frames = []
        for step in range(1, 41):       # the node skips clock jumps > 1 s: poll every 0.5 s
            frames += node.backend.frames_until(node.backend.t0 + 0.5 * step)
        full = [f for f in frames if len(f.blobs) == 3]
        assert full
        truth = node.backend.truth
        apart = []
        for f in full:
            markers = truth(f.capture_time)
            true_px = np.sort(np.round(node.render_camera.project(markers))[:, 0])
            file_px = np.sort(node.camera.project(markers)[:, 0])
            np.testing.assert_allclose(np.sort(f.blobs[:, 0]), true_px, atol=3.0)
            apart.append(np.abs(true_px - file_px).max())
        # where in the image the winder is depends on when the test runs: somewhere the
        # 5 cm and 2 % put the true blobs well off what the rig file predicts
        assert max(apart) > 5.0, apart
    finally:
        close(node, context)
    node, context = make_node(camera_id=1)
    try:
        assert node.render_camera is node.camera      # '' = rig_file
        assert node.backend.params.mandrel_centre_xy == (site.route.centre_x,
                                                         site.route.centre_y)
    finally:
        close(node, context)
