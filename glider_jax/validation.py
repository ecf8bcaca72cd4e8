"""Input checks that run on concrete values before anything is compiled."""

from __future__ import annotations

import jax
import numpy as np


def _interval(low, high, low_open: bool, high_open: bool) -> str:
    left = "(" if low_open or low is None else "["
    right = ")" if high_open or high is None else "]"
    low_s = "-inf" if low is None else f"{low:g}"
    high_s = "inf" if high is None else f"{high:g}"
    return f"{left}{low_s}, {high_s}{right}"


def check_range(
    name: str,
    value,
    *,
    low: float | None = None,
    high: float | None = None,
    low_open: bool = False,
    high_open: bool = False,
) -> None:
    """Raise ValueError unless every element of ``value`` lies in the interval.

    The message names the field, the offending value and the allowed range.
    Tracers (values inside a jit) cannot be checked and are let through.
    """
    if isinstance(value, jax.core.Tracer):
        return
    arr = np.asarray(value, dtype=np.float64)
    bad = ~np.isfinite(arr)
    if low is not None:
        bad |= (arr <= low) if low_open else (arr < low)
    if high is not None:
        bad |= (arr >= high) if high_open else (arr > high)
    if np.any(bad):
        shown = arr[bad].flat[0] if arr.ndim else float(arr)
        raise ValueError(
            f"{name} = {shown:g} is outside the allowed range "
            f"{_interval(low, high, low_open, high_open)}"
        )


def check_shape(name: str, value, shape_tail: tuple[int, ...]) -> None:
    """Raise ValueError unless the trailing axes of ``value`` equal ``shape_tail``."""
    shape = tuple(np.shape(value))
    n = len(shape_tail)
    if len(shape) < n or shape[len(shape) - n :] != shape_tail:
        raise ValueError(
            f"{name} has shape {shape}; its trailing axes must be {shape_tail}"
        )
