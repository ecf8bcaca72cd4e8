"""The random start heading, and the rotational symmetry that makes it useful.

A Gaussian updraft centred at the origin is symmetric under rotation about the
vertical axis, and none of the 12 cues depends on position or heading, so a start
rotated about the centre by phi with its heading turned by phi flies the same
observations and rewards. The eight evaluation starts are such rotations of the
training start (each with heading +x), so a start heading drawn from the whole
circle at (-50, -50) trains on all eight of them.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from glider_jax import SoaringEnv, make_env_params

ENV = SoaringEnv()


@jax.jit
def _headings_jit(params, keys):
    return jax.vmap(lambda k: ENV.reset(k, params)[1])(keys).flight.euler[:, 2]


def _reset_headings(params, n: int, seed: int = 0) -> np.ndarray:
    """Start headings (rad) of n resets; one compile per n (float32 leaves)."""
    params.validate()
    keys = jax.random.split(jax.random.PRNGKey(seed), n)
    leaves = jax.tree.map(lambda x: jnp.asarray(x, jnp.float32), params)
    return np.asarray(_headings_jit(leaves, keys))


def test_zero_spread_keeps_the_papers_fixed_heading():
    params = make_env_params(start_heading_deg=30.0)
    headings = _reset_headings(params, 4000)  # the size the next test compiles
    np.testing.assert_array_equal(headings, np.float32(params.start_heading))


def test_spread_draws_uniformly_within_the_range():
    params = make_env_params(start_heading_deg=20.0, start_heading_spread_deg=90.0)
    headings = np.degrees(_reset_headings(params, 4000))
    assert headings.min() >= 20.0 - 90.0 - 1e-4
    assert headings.max() <= 20.0 + 90.0 + 1e-4
    # A uniform draw on [-70, 110] deg: mean 20, std 180 / sqrt(12) = 52.0 deg.
    assert abs(headings.mean() - 20.0) < 3.0
    assert abs(headings.std() - 180.0 / np.sqrt(12.0)) < 2.0
    np.testing.assert_array_equal(headings, np.degrees(_reset_headings(params,
                                                                       4000)))


def test_spread_out_of_range_is_refused():
    with pytest.raises(ValueError, match="start_heading_spread"):
        make_env_params(start_heading_spread_deg=200.0)


@jax.jit
def _fly_jit(params, actions: jax.Array):
    def body(state, action):
        obs, state, reward, *_ = ENV.step_env(jax.random.PRNGKey(0), state, action,
                                              params)
        return state, (obs, reward)

    _, state = ENV.reset(jax.random.PRNGKey(0), params)
    return jax.lax.scan(body, state, actions)[1]


def _fly(params, actions: jax.Array):
    """Observations (T, 12) and rewards (T,) for a fixed action sequence.

    One compiled rollout for every call: the params' leaves are passed as float32
    arrays, so that new start values (Python or NumPy floats) do not retrace.
    """
    params.validate()
    leaves = jax.tree.map(lambda x: jnp.asarray(x, jnp.float32), params)
    return _fly_jit(leaves, actions)


@pytest.mark.parametrize("phi_deg", [45.0, 135.0, 180.0])
def test_rotated_start_flies_the_same_observations(phi_deg):
    phi = np.radians(phi_deg)
    x0, y0 = -50.0, -50.0
    xr = np.cos(phi) * x0 - np.sin(phi) * y0
    yr = np.sin(phi) * x0 + np.cos(phi) * y0
    t = jnp.arange(30.0)
    actions = jnp.stack([0.6 * jnp.sin(0.3 * t), 0.8 * jnp.cos(0.2 * t)], axis=1)
    obs0, r0 = _fly(make_env_params(start_x=x0, start_y=y0), actions)
    obs1, r1 = _fly(make_env_params(start_x=xr, start_y=yr, start_heading=phi),
                    actions)
    tol = 1e-4 * float(jnp.max(jnp.abs(r0)))  # float32 round-off measured 1e-5
    np.testing.assert_allclose(r1, r0, atol=tol)
    scale = jnp.maximum(jnp.max(jnp.abs(obs0), axis=0), 1e-3)
    np.testing.assert_allclose(obs1 / scale, obs0 / scale, atol=1e-4)
    # Control: the rotated position with the heading left at +x flies differently.
    _, r2 = _fly(make_env_params(start_x=xr, start_y=yr), actions)
    assert float(jnp.max(jnp.abs(r2 - r0))) > 100 * tol
