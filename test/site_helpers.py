"""The default rig for the tests: ``default_site()``, ``params/rig.yaml`` loaded once.

The ``site`` fixture (test/conftest.py) returns it; code that needs the rig outside a
fixture (module constants, ``lru_cache`` set-ups) calls ``default_site()``. Every test of
a session shares this one Site, so its cameras' ``position`` and ``rotation`` arrays are
read-only: a test that changes them in place fails there instead of moving a camera under
the tests after it. Make a changed rig with ``dataclasses.replace`` (or write a rig file).
"""

from __future__ import annotations

from functools import lru_cache
from pathlib import Path

from lsvls_core.rig import load_site, Site

DEFAULT_RIG = Path(__file__).resolve().parents[1] / 'params' / 'rig.yaml'


@lru_cache(maxsize=1)
def default_site() -> Site:
    """The default rig (``params/rig.yaml``), shared and read-only (module doc)."""
    site = load_site(DEFAULT_RIG)
    for cam in site.cameras:
        cam.position.setflags(write=False)
        cam.rotation.setflags(write=False)
    return site
