"""Coverage planning (camera_scheduler.coverage): the greedy interval cover and releases."""

from hypothesis import given, settings
from hypothesis import strategies as st
import numpy as np

from camera_scheduler import coverage

TAUS = np.arange(0.0, 2.01, 0.05)        # 41 samples, 0..2 s


def _views(*spans: tuple[float, float]) -> np.ndarray:
    """(S, C) bool: camera c sees the samples with tau in [start, end)."""
    return np.column_stack([(TAUS >= a - 1e-9) & (TAUS < b - 1e-9) for a, b in spans])


def test_run_lengths_count_consecutive_samples_from_each():
    mask = np.array([[1, 0], [1, 1], [0, 1], [1, 1]], dtype=bool)
    np.testing.assert_array_equal(coverage.run_lengths(mask), [[2, 0], [1, 3], [0, 2], [1, 1]])


def test_nothing_is_woken_while_the_awake_camera_covers_the_look_ahead():
    views = _views((0.0, 3.0), (0.5, 3.0))
    weak = np.zeros_like(views)
    wake = coverage.plan_wakes(views, views, weak, TAUS, np.array([0.0, np.inf]),
                               np.array([0.4, 0.4]), np.array([True, False]),
                               np.array([False, True]), 1, 0.1)
    assert wake == []


def test_the_incoming_camera_is_woken_just_in_time_with_the_overlap():
    # camera 0 leaves at 1.0 s; camera 1 sees from 0.6 s; its horizon 0.4 s + overlap 0.1 s
    views = _views((0.0, 1.0), (0.6, 3.0))
    weak = np.zeros_like(views)
    args = dict(weak=weak, horizon_s=np.array([0.4, 0.4]), active=np.array([True, False]),
                candidates=np.array([False, True]), min_cameras=1, overlap_s=0.1)
    assert coverage.plan_wakes(views, views, taus=TAUS, ready_s=np.array([0.0, np.inf]),
                               **args) == []
    # 0.55 s later the gap (at 1.0 s from then 0.45 s) is within 0.5 s: wake now
    shifted = TAUS + 0.55
    views2 = np.column_stack([shifted < 1.0, shifted >= 0.6])
    assert [c for c, _ in coverage.plan_wakes(
        views2, views2, taus=TAUS, ready_s=np.array([0.0, np.inf]),
        **{**args, 'weak': np.zeros_like(views2)})] == [1]


def test_the_camera_that_keeps_seeing_longest_is_chosen():
    views = _views((0.0, 0.3), (0.2, 0.9), (0.25, 2.0))
    weak = np.zeros_like(views)
    wake = coverage.plan_wakes(views, views, weak, TAUS, np.array([0.0, np.inf, np.inf]),
                               np.full(3, 0.2), np.array([True, False, False]),
                               np.array([False, True, True]), 1, 0.1)
    assert [c for c, _ in wake] == [2]


def test_a_weak_view_wants_a_second_camera():
    views = _views((0.0, 3.0), (0.0, 3.0))
    weak = np.zeros_like(views)
    weak[:, 0] = True                      # camera 0's markers near its edge all along
    wake = coverage.plan_wakes(views, views, weak, TAUS, np.array([0.0, np.inf]),
                               np.array([0.1, 0.1]), np.array([True, False]),
                               np.array([False, True]), 1, 0.1)
    assert [c for c, _ in wake] == [1]


def test_min_cameras_two_wakes_two():
    views = _views((0.0, 0.0), (0.0, 3.0), (0.0, 3.0))
    weak = np.zeros_like(views)
    wake = coverage.plan_wakes(views, views, weak, TAUS, np.full(3, np.inf), np.full(3, 0.1),
                               np.zeros(3, dtype=bool), np.ones(3, dtype=bool), 2, 0.1)
    assert sorted(c for c, _ in wake) == [1, 2]


def test_no_candidate_sees_the_gap_then_nothing_is_woken_for_it():
    views = _views((0.0, 0.5), (1.5, 3.0))
    weak = np.zeros_like(views)
    wake = coverage.plan_wakes(views, views, weak, TAUS, np.array([0.0, np.inf]),
                               np.array([0.4, 2.0]), np.array([True, False]),
                               np.array([False, True]), 1, 0.1)
    assert wake == []          # camera 1 sees only from 1.5 s; the gap at 0.5 s is not its


def test_the_camera_with_the_shorter_view_is_released_first():
    views = _views((0.0, 0.6), (0.0, 3.0))
    weak = np.zeros_like(views)
    out = coverage.redundant(views, weak, TAUS, np.zeros(2), np.ones(2, dtype=bool),
                             np.ones(2, dtype=bool), 1, 1.0)
    assert out == [0]


def test_a_camera_the_others_cannot_replace_stays():
    views = _views((0.0, 2.0), (0.0, 0.5))
    weak = np.zeros_like(views)
    out = coverage.redundant(views, weak, TAUS, np.zeros(2), np.ones(2, dtype=bool),
                             np.array([True, False]), 1, 1.0)
    assert out == []


def test_a_camera_not_yet_ready_does_not_replace_one_that_delivers():
    views = _views((0.0, 3.0), (0.0, 3.0))
    weak = np.zeros_like(views)
    out = coverage.redundant(views, weak, TAUS, np.array([0.0, 0.3]), np.ones(2, dtype=bool),
                             np.array([True, False]), 1, 1.0)
    assert out == []


@settings(max_examples=200, deadline=None)
@given(st.integers(1, 3), st.lists(st.tuples(st.floats(0.0, 2.0), st.floats(0.0, 2.0)),
                                   min_size=1, max_size=6),
       st.lists(st.booleans(), min_size=6, max_size=6))
def test_releases_never_open_a_gap_the_cameras_closed(min_cameras, spans, on):
    """Property: after ``redundant`` releases, every sample in the window has as many covers
    as it needs, or as many as it had (a camera is only let go where the others suffice)."""
    spans = [(min(a, b), max(a, b)) for a, b in spans]
    views = _views(*spans)
    c = views.shape[1]
    active = np.array(on[:c])
    weak = np.zeros_like(views)
    ready = np.zeros(c)
    before, _ = coverage.covered_counts(views, weak, TAUS, ready, active)
    out = coverage.redundant(views, weak, TAUS, ready, active, active, min_cameras, 1.0)
    after_active = active.copy()
    after_active[out] = False
    after, _ = coverage.covered_counts(views, weak, TAUS, ready, after_active)
    window = TAUS <= 1.0
    assert np.all((after[window] >= min_cameras) | (after[window] == before[window]))
