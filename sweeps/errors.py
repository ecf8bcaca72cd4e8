"""The errors every room of sweeps may raise; a leaf module (imports nothing of
sweeps), so that storage, distributed and cli can all use them without a circle."""

from __future__ import annotations


class UsageError(ValueError):
    """A bad command line or a run folder that cannot be used (exit status 2)."""


class NonFiniteFlights(RuntimeError):
    """Flights met a non-finite state (exit status 3, unless --allow-nonfinite):
    their R counts only the steps before it, which would pass for a crash."""
