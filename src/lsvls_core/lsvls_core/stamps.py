"""Time stamps: a ``sec``/``nanosec`` pair (builtin_interfaces/Time or any object with
those two integer fields) as float seconds.
"""

from __future__ import annotations


def stamp_to_seconds(stamp) -> float:
    """A stamp with fields ``sec`` and ``nanosec`` -> float seconds."""
    return stamp.sec + stamp.nanosec * 1e-9
