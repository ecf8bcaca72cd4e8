"""The errors every room of sweeps may raise; a leaf module (imports nothing of
sweeps), so that storage, distributed and cli can all use them without a circle."""

from __future__ import annotations


class UsageError(ValueError):
    """A bad command line or a run folder that cannot be used (exit status 2)."""
