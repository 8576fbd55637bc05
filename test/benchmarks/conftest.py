"""Benchmark targets as ratios to a reference timed in the same process.

Machines differ in speed, so no benchmark states its target in microseconds: each states it
as ``subject time / reference time``, the reference being a plain-numpy (or plain-Python, or
peer-library) version of the same work written in the benchmark, timed in the same test.
The ``ratio`` fixture measures that ratio and fails the test above its target:

* both callables are timed in turn, ``rounds`` samples each, the one that goes first
  alternating; a sample is as many calls as last at least ``min_sample_s``;
* the clock is ``time.process_time`` (CPU time of this process: on a shared machine the
  time other processes take the core does not count);
* ratio = median time per call of the subject / median time per call of the reference.

``make bench`` (``pytest test/benchmarks --benchmark-enable --benchmark-only``) prints every
ratio with its target at the end of the run; they are also in each benchmark's
``extra_info`` (``--benchmark-json``). Under ``pytest test`` the benchmarks are disabled
(``--benchmark-disable`` in pytest.ini): each benchmark then runs its subject once, and
``ratio`` calls subject and reference once (a smoke test) and measures nothing.
"""

from __future__ import annotations

from dataclasses import dataclass
import gc
import math
import statistics
import time
from typing import Callable

import pytest

CLOCK = time.process_time


@dataclass(frozen=True)
class Ratio:
    """One measured ratio: per-call medians (s) of subject and reference, and the target."""

    test: str
    label: str
    subject_s: float
    reference_s: float
    target: float

    @property
    def value(self) -> float:
        return self.subject_s / self.reference_s

    @property
    def met(self) -> bool:
        return self.value <= self.target

    def line(self) -> str:
        return (f'{self.test} [{self.label}]: {self.value:.2f} (target <= {self.target:g}; '
                f'{self.subject_s * 1e6:.1f} us / {self.reference_s * 1e6:.1f} us)')


RESULTS: list[Ratio] = []


def _calls_per_sample(fn: Callable[[], object], min_sample_s: float) -> int:
    t0 = CLOCK()
    fn()
    once = max(CLOCK() - t0, 1e-7)
    return max(1, math.ceil(min_sample_s / once))


def _sample(fn: Callable[[], object], calls: int) -> float:
    t0 = CLOCK()
    for _ in range(calls):
        fn()
    return (CLOCK() - t0) / calls


def interleaved_medians(subject: Callable[[], object], reference: Callable[[], object], *,
                        rounds: int, min_sample_s: float) -> tuple[float, float]:
    """Median time per call (s) of ``subject`` and ``reference``, timed in turn."""
    for fn in (subject, reference):   # warm-up (imports, caches)
        fn()
    n_sub = _calls_per_sample(subject, min_sample_s)
    n_ref = _calls_per_sample(reference, min_sample_s)
    gc.collect()
    subs, refs = [], []
    for k in range(rounds):
        if k % 2:
            refs.append(_sample(reference, n_ref))
            subs.append(_sample(subject, n_sub))
        else:
            subs.append(_sample(subject, n_sub))
            refs.append(_sample(reference, n_ref))
    return statistics.median(subs), statistics.median(refs)


@pytest.fixture
def ratio(benchmark, request):
    """``ratio(subject, reference, target, label=..., rounds=..., min_sample_s=...)``: the
    measured Ratio, the test failing above ``target`` (module doc); None when the
    benchmarks are disabled (subject and reference then run once).
    """
    def check(subject: Callable[[], object], reference: Callable[[], object], target: float,
              *, label: str = 'vs reference', rounds: int = 60,
              min_sample_s: float = 2e-3) -> Ratio | None:
        if benchmark.disabled:
            subject()
            reference()
            return None
        sub, ref = interleaved_medians(subject, reference, rounds=rounds,
                                       min_sample_s=min_sample_s)
        result = Ratio(request.node.name, label, sub, ref, target)
        RESULTS.append(result)
        benchmark.extra_info[f'ratio {label}'] = round(result.value, 3)
        benchmark.extra_info[f'ratio target {label}'] = target
        assert result.met, f'over target: {result.line()}'
        return result
    return check


@pytest.hookimpl(trylast=True)   # after pytest-benchmark's table
def pytest_terminal_summary(terminalreporter):
    if not RESULTS:
        return
    terminalreporter.section('benchmark ratios (subject / reference, CPU time, same process)')
    for result in RESULTS:
        terminalreporter.write_line(('' if result.met else 'OVER TARGET ') + result.line())
