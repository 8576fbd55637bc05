"""Loading the rig from a node's ``rig_file`` parameter."""

from __future__ import annotations

from lsvls_core.paths import default_rig_file
from lsvls_core.rig import load_site, Site


def load_rig_parameter(value: str) -> Site:
    """Load the site named by a ``rig_file`` parameter ('' = the default rig)."""
    return load_site(value or default_rig_file())
