import math

from hypothesis import given, settings
from hypothesis import strategies as st
import numpy as np
import pytest

from lsvls_core.camera import focal_lengths_from_fov, PinholeCamera, rotation_look_at
from lsvls_core.config import ConfigError
from lsvls_core.markers import MarkerLayout, pose_covariance, pose_from_markers, pose_jacobian
from lsvls_core.rig import load_site, site_from_dict, site_to_dict
from lsvls_core.rig_design import route_coverage


def make_camera():
    fx, fy = focal_lengths_from_fov(1024, 768, math.radians(45), math.radians(30))
    pos = np.array([1.0, 0.5, 3.5])
    return PinholeCamera(1, pos, rotation_look_at(pos, [1.8, 0.7, 0.3], [0, 1, 0]), fx, fy)


def test_focal_lengths_match_paper_fov():
    fx, fy = focal_lengths_from_fov(1024, 768, math.radians(45), math.radians(30))
    assert fx == pytest.approx(1236.1, abs=0.1)
    assert fy == pytest.approx(1433.1, abs=0.1)


def test_rotation_is_proper():
    cam = make_camera()
    assert np.allclose(cam.rotation.T @ cam.rotation, np.eye(3))
    assert np.linalg.det(cam.rotation) == pytest.approx(1.0)


@settings(max_examples=200, deadline=None)
@given(st.floats(0, 1023), st.floats(0, 767), st.floats(0.5, 8.0))
def test_back_projection_round_trip(u, v, depth):
    cam = make_camera()
    origin, direction = cam.back_project([[u, v]])
    optical_z = direction[0] @ cam.rotation[:, 2]
    point = origin + direction[0] * depth / optical_z
    assert np.allclose(cam.project(point[None])[0], [u, v], atol=1e-6)


def test_projection_matrix_matches_project():
    cam = make_camera()
    pts = np.array([[1.8, 0.7, 0.3], [1.5, 1.0, 0.0]])
    hom = cam.projection_matrix @ np.column_stack([pts, np.ones(2)]).T
    assert np.allclose((hom[:2] / hom[2]).T, cam.project(pts))


def test_behind_camera_is_nan_and_not_seen():
    cam = make_camera()
    behind = cam.position + cam.rotation[:, 2] * -1.0
    assert np.isnan(cam.project(behind[None])).all()
    assert not cam.sees(behind[None])[0]


def test_footprint_corners_project_to_corner_pixels():
    cam = make_camera()
    corners = cam.footprint(0.3)
    pts = np.column_stack([corners, np.full(4, 0.3)])
    assert np.allclose(cam.project(pts), [[0, 0], [0, 768], [1024, 768], [1024, 0]], atol=1e-6)


def test_visibility_margin():
    cam = make_camera()
    centre = cam.pixel_to_plane([[512, 384]], 0.3)
    edge = cam.pixel_to_plane([[5, 384]], 0.3)
    assert cam.sees(centre, 10)[0] and cam.sees(edge, 0)[0] and not cam.sees(edge, 10)[0]


def test_default_rig_sees_every_route_point_twice(site):
    assert len(site.cameras) == 16
    cov = route_coverage(site)
    assert cov.min_cameras >= 2
    for first in range(1, 16, 2):
        assert 2.5 < cov.pair_on_time(first) < 3.5
        nxt = first + 2 if first < 15 else 1
        assert cov.pair_overlap(first, nxt) > 0.3


def test_site_round_trip(site):
    again = site_from_dict(site_to_dict(site))
    for a, b in zip(site.cameras, again.cameras):
        assert np.allclose(a.projection_matrix, b.projection_matrix, atol=1e-3)


@pytest.mark.parametrize('mutate, needle', [
    (lambda c: c.pop('id'), "field 'id': missing"),
    (lambda c: c.update(fx=-1.0), "camera 1: field 'fx': must be positive"),
    (lambda c: c.update(fx=0.0), "camera 1: field 'fx': must be positive"),
    (lambda c: c.update(position=[float('nan'), 0.0, 3.0]), 'must be finite'),
    (lambda c: c.update(colour='red'), "camera 1: field 'colour': unknown key"),
    (lambda c: c.update(look_at=list(c['position'])), 'coincides'),
])
def test_bad_rig_names_file_camera_field(tmp_path, site, mutate, needle):
    data = site_to_dict(site)
    cam = data['lsvls_rig']['cameras'][0]
    cam['look_at'] = [1.8, 0.7, 0.3]
    cam.pop('orientation_xyzw')
    mutate(cam)
    import yaml
    path = tmp_path / 'bad_rig.yaml'
    path.write_text(yaml.safe_dump(data))
    with pytest.raises(ConfigError) as info:
        load_site(path)
    assert str(path) in str(info.value) and needle in str(info.value)


def test_duplicate_camera_id(tmp_path, site):
    import yaml
    data = site_to_dict(site)
    data['lsvls_rig']['cameras'][1]['id'] = 1
    path = tmp_path / 'dup.yaml'
    path.write_text(yaml.safe_dump(data))
    with pytest.raises(ConfigError, match='camera 1.*duplicate'):
        load_site(path)


def test_malformed_yaml(tmp_path):
    path = tmp_path / 'broken.yaml'
    path.write_text('lsvls_rig: [unclosed')
    with pytest.raises(ConfigError, match='not valid YAML'):
        load_site(path)


@settings(max_examples=200, deadline=None)
@given(st.floats(-5, 5), st.floats(-5, 5), st.floats(-1, 2), st.floats(-math.pi, math.pi))
def test_pose_from_markers_inverts_layout(x, y, z, theta):
    layout = MarkerLayout()
    pose = pose_from_markers(layout.world_points(x, y, z, theta))
    assert np.allclose(pose[:3], [x, y, z], atol=1e-9)
    assert math.cos(pose[3] - theta) == pytest.approx(1.0, abs=1e-9)


def test_pose_jacobian_numeric():
    layout = MarkerLayout()
    m = layout.world_points(1.0, 2.0, 0.3, 0.7).ravel()
    jac = pose_jacobian(m.reshape(3, 3))
    num = np.zeros((4, 9))
    for k in range(9):
        d = np.zeros(9)
        d[k] = 1e-6
        num[:, k] = (pose_from_markers((m + d).reshape(3, 3))
                     - pose_from_markers((m - d).reshape(3, 3))) / 2e-6
    assert np.allclose(jac, num, atol=1e-6)


@settings(max_examples=50, deadline=None)
@given(st.floats(-5, 5), st.floats(-5, 5), st.floats(-math.pi, math.pi), st.integers(0, 2**32 - 1))
def test_pose_covariance_is_the_jacobian_sandwich(x, y, theta, seed):
    markers = MarkerLayout().world_points(x, y, 0.3, theta)
    rng = np.random.default_rng(seed)
    a = rng.normal(0.0, 1e-3, (3, 3, 3))
    covs = a @ a.transpose(0, 2, 1) + 1e-8 * np.eye(3)  # three SPD marker covariances
    jac = pose_jacobian(markers)
    block = np.zeros((9, 9))
    for k in range(3):
        block[3 * k:3 * k + 3, 3 * k:3 * k + 3] = covs[k]
    assert np.allclose(pose_covariance(markers, covs), jac @ block @ jac.T, rtol=1e-9,
                       atol=1e-18)


@given(st.lists(st.floats(-1.0, 1.0), min_size=4, max_size=4).filter(
    lambda q: np.linalg.norm(q) > 1e-3))
def test_quaternion_to_matrix_is_scipys(quat):
    from scipy.spatial.transform import Rotation

    from lsvls_core.camera import quaternion_to_matrix
    expected = Rotation.from_quat(np.array(quat) / np.linalg.norm(quat)).as_matrix()
    np.testing.assert_allclose(quaternion_to_matrix(quat), expected, atol=1e-12)
