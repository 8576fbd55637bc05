from lsvls_core.route import CircularRoute
from winder_controller.controller_core import WinderControllerCore
from winder_controller.plant import WinderPlant

ROUTE = CircularRoute()


def test_plant_step_5ms(benchmark):
    plant = WinderPlant.on_route(ROUTE, speed=ROUTE.speed)
    benchmark(plant.step, 0.005, ROUTE.speed, ROUTE.angular_rate)


def test_controller_odometry_and_tick(benchmark):
    core = WinderControllerCore(ROUTE)
    state = {'t': 0.0}

    def once():
        state['t'] += 0.02
        t = state['t']
        core.on_odometry(t, 2.0, 0.0, 1.5707963, 0.7, 0.35, 0.0, t)
        return core.tick(t)
    benchmark(once)
