"""The search's start disc when the scheduler's clock changes base before its first step."""

from camera_scheduler.core import CameraScheduler


def test_the_start_disc_grows_from_the_first_step_when_the_clock_changed_base(site):
    # a node on use_sim_time reads 0 when it makes the scheduler, then the simulator's clock
    sched = CameraScheduler(site, start_time=0.0)
    t = 1.8e9
    sched.step(t)
    assert sched.search_region(t)[3] < 0.5
    assert 2 <= len(sched.awake()) <= sched.config.max_search_cameras
    later = CameraScheduler(site, start_time=t)      # same base: the disc grows from it
    later.step(t + 2.0)
    assert later.search_region(t + 2.0)[3] >= 2.0 * later.config.search_speed_m_s - 1e-9
