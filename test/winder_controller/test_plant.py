import math

from hypothesis import given, settings
from hypothesis import strategies as st
import numpy as np
import pytest

from lsvls_core.markers import MarkerLayout, pose_from_markers
from lsvls_core.route import CircularRoute
from winder_controller.plant import MandrelModel, PlantLimits, WinderPlant, WinderState


def plant_at(v=0.0, w=0.0, yaw=0.0, **kwargs):
    return WinderPlant(initial=WinderState(0.0, 0.0, 0.0, 0.3, yaw, v, w), **kwargs)


def test_constant_twist_follows_the_exact_arc():
    v, w = 0.7, 0.35
    plant = plant_at(v, w, limits=PlantLimits(time_constant=0.05))
    for _ in range(400):
        s = plant.step(0.005, v, w)
    t = s.t
    assert t == pytest.approx(2.0, abs=1e-12)
    r = v / w
    assert s.x == pytest.approx(r * math.sin(w * t), abs=1e-9)
    assert s.y == pytest.approx(r * (1.0 - math.cos(w * t)), abs=1e-9)
    assert s.yaw == pytest.approx(w * t, abs=1e-12)
    assert plant.distance_travelled == pytest.approx(v * t, abs=1e-9)


def test_first_order_lag_step_response():
    tau = 0.2
    plant = plant_at(limits=PlantLimits(time_constant=tau, max_acceleration=100.0,
                                        max_yaw_acceleration=100.0))
    for k in range(1, 101):
        s = plant.step(0.01, 0.3, 0.2)
        t = 0.01 * k
        assert s.v == pytest.approx(0.3 * (1.0 - math.exp(-t / tau)), abs=1e-12)
        assert s.w == pytest.approx(0.2 * (1.0 - math.exp(-t / tau)), abs=1e-12)


def test_acceleration_and_yaw_acceleration_limits():
    plant = plant_at(limits=PlantLimits(max_acceleration=0.5, max_yaw_acceleration=1.0,
                                        time_constant=0.01))
    previous = plant.state
    for _ in range(100):
        s = plant.step(0.01, 1.4, 1.4)
        assert (s.v - previous.v) / 0.01 <= 0.5 + 1e-9
        assert (s.w - previous.w) / 0.01 <= 1.0 + 1e-9
        previous = s
    assert s.v == pytest.approx(0.5, abs=1e-9)  # still ramping at 0.5 m/s^2 after 1 s
    assert s.w == pytest.approx(1.0, abs=1e-9)


def test_speed_and_yaw_rate_saturate():
    plant = plant_at(limits=PlantLimits(max_speed=1.0, max_reverse_speed=0.2, max_yaw_rate=0.5))
    assert plant.saturate(5.0, -5.0) == (1.0, -0.5)
    assert plant.saturate(-5.0, 5.0) == (-0.2, 0.5)
    for _ in range(500):
        s = plant.step(0.01, 5.0, 5.0)
    assert s.v == pytest.approx(1.0)
    assert s.w == pytest.approx(0.5)
    assert plant.command == (1.0, 0.5)


def test_no_lag_moves_at_the_rate_limit():
    plant = plant_at(limits=PlantLimits(time_constant=0.0, max_acceleration=1.0))
    s = plant.step(0.3, 1.0, 0.0)
    assert s.v == pytest.approx(0.3)
    s = plant.step(1.0, 1.0, 0.0)
    assert s.v == pytest.approx(1.0)


@settings(max_examples=30, deadline=None)
@given(st.floats(0.001, 0.05), st.floats(-0.5, 1.5), st.floats(-1.5, 1.5))
def test_step_size_does_not_change_the_trajectory(dt, v, w):
    coarse, fine = plant_at(), plant_at()
    total = 1.0
    n = max(1, round(total / dt))
    coarse.step(total, v, w)
    for _ in range(n):
        fine.step(total / n, v, w)
    a, b = coarse.state, fine.state
    assert a.t == pytest.approx(b.t, abs=1e-12)
    assert math.hypot(a.x - b.x, a.y - b.y) < 1e-6
    assert a.yaw == pytest.approx(b.yaw, abs=1e-6)


def test_markers_define_the_pose():
    layout = MarkerLayout(rear_separation=0.4, front_offset=0.5)
    plant = WinderPlant(layout=layout, initial=WinderState(0.0, 1.0, 2.0, 0.3, 0.7, 0.0, 0.0))
    markers = plant.markers()
    assert markers.shape == (3, 3)
    assert np.allclose(pose_from_markers(markers), [1.0, 2.0, 0.3, 0.7])
    assert np.linalg.norm(markers[0] - markers[1]) == pytest.approx(0.4)
    assert np.linalg.norm(markers[2] - 0.5 * (markers[0] + markers[1])) == pytest.approx(0.5)
    # p1 is rear-left: on the left of the heading
    left = np.array([-math.sin(0.7), math.cos(0.7), 0.0])
    assert (markers[0] - markers[1]) @ left == pytest.approx(0.4)


def test_on_route_start_is_on_the_route_and_tangent():
    route = CircularRoute(radius=2.5, centre_x=1.0, centre_y=-1.0, height=0.4)
    plant = WinderPlant.on_route(route, azimuth=1.0, speed=route.speed)
    s = plant.state
    assert math.hypot(s.x - 1.0, s.y + 1.0) == pytest.approx(2.5)
    assert s.yaw == pytest.approx(1.0 + math.pi / 2)
    assert s.z == pytest.approx(0.4)
    assert s.w == pytest.approx(route.angular_rate)


def test_helix_pitch_is_rise_rate_times_lap():
    route = CircularRoute()
    rate = 0.01
    plant = WinderPlant.on_route(route, speed=route.speed,
                                 mandrel=MandrelModel(rise_rate=rate, sample_period=0.02))
    for _ in range(int(2.0 * route.lap_period / 0.01)):
        plant.step(0.01, route.speed, route.angular_rate)
    pts = plant.helix_points()
    stamps = plant.helix_stamps()
    assert len(pts) == len(stamps) > 1700
    assert np.allclose(np.hypot(pts[:, 0], pts[:, 1]), route.radius, atol=1e-6)
    # newest point at the lay height, older points raised by the mandrel
    assert pts[-1, 2] == pytest.approx(route.height, abs=1e-9)
    assert np.allclose(pts[:, 2], route.height + rate * (plant.time - stamps))
    # the same azimuth one lap earlier is one pitch higher
    i = len(pts) - 1 - round(route.lap_period / 0.02)
    assert pts[i, 2] - pts[-1, 2] == pytest.approx(rate * route.lap_period, abs=0.02 * rate)
    assert np.allclose(pts[i, :2], pts[-1, :2], atol=0.02 * route.speed)
    assert plant.mandrel_height() == pytest.approx(rate * plant.time)
    fixed = plant.helix_points(mandrel_frame=True)
    assert np.all(np.diff(fixed[:, 2]) <= 0.0)


def test_helix_keeps_at_most_max_points():
    plant = plant_at(mandrel=MandrelModel(sample_period=0.01, max_points=50))
    plant.step(5.0, 0.5, 0.2)
    assert len(plant.helix_points()) == 50


@pytest.mark.parametrize('bad', [math.nan, math.inf])
def test_bad_command_or_dt_raises(bad):
    plant = plant_at()
    with pytest.raises(ValueError):
        plant.step(0.01, bad, 0.0)
    with pytest.raises(ValueError):
        plant.step(bad, 0.0, 0.0)
    with pytest.raises(ValueError):
        plant.step(-0.01, 0.0, 0.0)


@pytest.mark.parametrize('kwargs', [{'max_speed': 0.0}, {'max_acceleration': -1.0},
                                    {'time_constant': -0.1}, {'max_yaw_rate': math.nan},
                                    {'max_reverse_speed': -0.5}])
def test_bad_limits_are_refused(kwargs):
    with pytest.raises(ValueError):
        PlantLimits(**kwargs)


def test_bad_mandrel_and_state_are_refused():
    with pytest.raises(ValueError):
        MandrelModel(rise_rate=-0.1)
    with pytest.raises(ValueError):
        MandrelModel(max_points=1)
    with pytest.raises(ValueError):
        WinderPlant(initial=WinderState(0.0, math.nan, 0.0, 0.0, 0.0, 0.0, 0.0))
