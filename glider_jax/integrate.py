"""Fixed-step Runge-Kutta 4 for pytrees."""

from __future__ import annotations

from collections.abc import Callable

import jax


def _axpy(a, x, y):
    return jax.tree.map(lambda xi, yi: yi + a * xi, x, y)


def rk4_step(f: Callable, y, t, dt):
    """One classical RK4 step of dy/dt = f(y, t) (a pytree of arrays), size dt (s)."""
    k1 = f(y, t)
    k2 = f(_axpy(0.5 * dt, k1, y), t + 0.5 * dt)
    k3 = f(_axpy(0.5 * dt, k2, y), t + 0.5 * dt)
    k4 = f(_axpy(dt, k3, y), t + dt)
    return jax.tree.map(
        lambda yi, a, b, c, d: yi + (dt / 6.0) * (a + 2.0 * (b + c) + d),
        y, k1, k2, k3, k4,
    )
