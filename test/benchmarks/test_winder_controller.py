"""Cost of one 5 ms plant step and of one controller period (odometry + tick).

Targets are ratios to a reference timed in the same process (test/benchmarks/conftest.py),
written here in plain Python (math only):

* the plant step against ``plain_unicycle``: 5 sub-steps of the unicycle with Simpson's
  rule for the position. The plant adds the command checks and saturation, the
  first-order lag with acceleration limits, the travelled distance and the helix samples;
* a controller period against ``plain_path_law``: the vector-field law on the circle
  (cross-track error, desired course, its rate, heading feedback) for the same odometry.
  The period adds the odometry checks, the watchdog, the pose prediction to the tick, the
  mode logic, the speed ramp and the yaw-rate limits, and the controlling signals.

Measured by ``make bench`` on this 2-core VM, four runs at load average 1.5-2.6 (lowest -
highest ratio), and the targets, about 1.5 x the highest (docs/performance.md, "make bench"):

* plant step / plain unicycle: 4.84 - 4.96 (target 7.5); 12.5-14.0 us against 2.5-2.9 us;
* odometry + tick / plain path law: 24.0 - 24.9 (target 37); 22.6-23.5 us against 0.9-1.0 us.
"""

import math

from lsvls_core.route import CircularRoute
from winder_controller.controller_core import WinderControllerCore
from winder_controller.plant import WinderPlant

ROUTE = CircularRoute()
PLANT_TARGET = 7.5
CONTROLLER_TARGET = 37.0


def plain_unicycle(v: float, w: float, dt: float = 0.005, substeps: int = 5):
    """Integrate the unicycle at (v, w) over ``dt`` in ``substeps`` Simpson steps."""
    state = [ROUTE.radius, 0.0, 0.5 * math.pi]

    def step():
        x, y, yaw = state
        h = dt / substeps
        for _ in range(substeps):
            yaw_m, yaw1 = yaw + 0.5 * h * w, yaw + h * w
            x += h / 6.0 * v * (math.cos(yaw) + 4.0 * math.cos(yaw_m) + math.cos(yaw1))
            y += h / 6.0 * v * (math.sin(yaw) + 4.0 * math.sin(yaw_m) + math.sin(yaw1))
            yaw = yaw1
        state[:] = x, y, yaw
        return x, y, yaw
    return step


def plain_path_law(x: float, y: float, yaw: float, v: float, k_field: float = 2.0,
                   k_heading: float = 3.0):
    """The circular vector-field law for one pose, plain Python."""
    radius = ROUTE.radius

    def law():
        rho = max(math.hypot(x - ROUTE.centre_x, y - ROUTE.centre_y), 0.05 * radius)
        phi = math.atan2(y - ROUTE.centre_y, x - ROUTE.centre_x)
        scaled = k_field * (rho - radius) / radius
        chi_d = phi + 0.5 * math.pi + math.atan(scaled)
        rel = yaw - phi
        chi_dot = (v * math.sin(rel) / rho
                   + k_field / radius * v * math.cos(rel) / (1.0 + scaled * scaled))
        err = math.remainder(chi_d - yaw, 2.0 * math.pi)
        return v, chi_dot + k_heading * err
    return law


def test_plant_step_5ms(benchmark, ratio):
    plant = WinderPlant.on_route(ROUTE, speed=ROUTE.speed)
    benchmark(plant.step, 0.005, ROUTE.speed, ROUTE.angular_rate)
    assert math.ceil(0.005 / plant.max_substep - 1e-9) == 5      # sub-steps, as the plain one
    ratio(lambda: plant.step(0.005, ROUTE.speed, ROUTE.angular_rate),
          plain_unicycle(ROUTE.speed, ROUTE.angular_rate), PLANT_TARGET,
          label='plant step / plain unicycle')


def test_controller_odometry_and_tick(benchmark, ratio):
    core = WinderControllerCore(ROUTE)
    state = {'t': 0.0}

    def once():
        state['t'] += 0.02
        t = state['t']
        core.on_odometry(t, 2.0, 0.0, 1.5707963, 0.7, 0.35, 0.0, t)
        return core.tick(t)
    benchmark(once)
    ratio(once, plain_path_law(2.0, 0.0, 1.5707963, 0.7), CONTROLLER_TARGET,
          label='odometry + tick / plain path law')
