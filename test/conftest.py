"""Test-wide set-up: import paths, loopback-only DDS, a private ROS domain per run, and the
``site`` fixture (the default rig)."""

from __future__ import annotations

import os
from pathlib import Path
import random
import sys

ROOT = Path(__file__).resolve().parents[1]
_SRC = [str(p) for p in sorted((ROOT / 'src').iterdir()) if (p / 'package.xml').exists()]
for path in reversed(_SRC):
    if path not in sys.path:
        sys.path.insert(0, path)
if str(ROOT / 'test') not in sys.path:
    sys.path.insert(0, str(ROOT / 'test'))

# Subprocesses (node processes) inherit these.
os.environ['PYTHONPATH'] = os.pathsep.join(
    _SRC + [p for p in os.environ.get('PYTHONPATH', '').split(os.pathsep) if p])
os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
os.environ.setdefault('ROS_DOMAIN_ID', str(random.SystemRandom().randint(1, 100)))
os.environ.setdefault('RCUTILS_LOGGING_BUFFERED_STREAM', '0')
os.environ['LSVLS_PARAMS_DIR'] = str(ROOT / 'params')

# Property tests are deterministic: every run draws the same examples (a seed derived from
# the test), so a test's outcome does not depend on the machine or on earlier runs.
# Counterexamples found are kept as explicit @example cases next to their tests.
from hypothesis import settings  # noqa: E402

settings.register_profile('lsvls', derandomize=True, database=None, print_blob=True)
# LSVLS_HYPOTHESIS_PROFILE=explore: fresh random examples (1000 where a test sets no count)
settings.register_profile('explore', derandomize=False, max_examples=1000, print_blob=True)
settings.load_profile(os.environ.get('LSVLS_HYPOTHESIS_PROFILE', 'lsvls'))

import pytest  # noqa: E402
from site_helpers import default_site  # noqa: E402


@pytest.fixture(scope='session')
def site():
    """The default rig, ``params/rig.yaml``: one Site for the whole session, its camera arrays
    read-only (``site_helpers.default_site``); do not change it, make a new one.
    """
    return default_site()
