"""Small rclpy helpers of this package."""

from __future__ import annotations

import functools
from typing import Any, Callable, TypeVar

F = TypeVar('F', bound=Callable[..., Any])


def shutdown_safe(method: F) -> F:
    """Wrap a node callback so a publish racing Ctrl-C (context already shut down) is quiet.

    rclpy's SIGINT handler shuts the context down while a timer callback may be
    running; its next ``publish`` then raises RCLError (a RuntimeError). Errors
    raised while the context is still valid propagate unchanged.
    """

    @functools.wraps(method)
    def wrapper(self: Any, *args: Any, **kwargs: Any) -> Any:
        try:
            return method(self, *args, **kwargs)
        except RuntimeError:
            if self.context.ok():
                raise
            return None

    return wrapper  # type: ignore[return-value]
