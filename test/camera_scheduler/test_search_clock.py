"""The search's start disc when the scheduler's clock changes base before its first step."""

from camera_scheduler.core import CameraScheduler
from lsvls_core.paths import default_rig_file
from lsvls_core.rig import load_site


def test_the_start_disc_grows_from_the_first_step_when_the_clock_changed_base():
    # a node on use_sim_time reads 0 when it makes the scheduler, then the simulator's clock
    site = load_site(default_rig_file())
    sched = CameraScheduler(site, start_time=0.0)
    t = 1.8e9
    sched.step(t)
    assert sched.search_region(t)[3] < 0.5
    assert 2 <= len(sched.awake()) <= sched.config.max_search_cameras
    later = CameraScheduler(site, start_time=t)      # same base: the disc grows from it
    later.step(t + 2.0)
    assert later.search_region(t + 2.0)[3] >= 2.0 * later.config.search_speed_m_s - 1e-9
