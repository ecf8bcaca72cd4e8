"""EnvParams.remat checkpoints each RK4 step of step_env: the flight and its
gradients are those without it (to float rounding), and a bad value is refused
before anything runs."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import glider_jax as gj

ENV = gj.SoaringEnv()


def _return_of(params, actions: jax.Array) -> jax.Array:
    """The summed reward of flying ``actions`` (T, 2) from the reset."""
    _, state = ENV.reset(jax.random.PRNGKey(0), params)

    def body(s, a):
        _, s, r, *_ = ENV.step_env(jax.random.PRNGKey(1), s, a, params)
        return s, r

    return jax.lax.scan(body, state, actions)[1].sum()


@pytest.mark.slow  # two compiles of a differentiated flight, about a minute
def test_remat_flies_and_differentiates_as_without_it():
    actions = jnp.tile(jnp.array([0.3, 0.5]), (3, 1))
    plain = gj.make_env_params()
    remat = gj.make_env_params(remat=True)
    value = jax.jit(jax.value_and_grad(_return_of, argnums=1))
    (r0, g0), (r1, g1) = value(plain, actions), value(remat, actions)
    np.testing.assert_allclose(r1, r0, rtol=1e-6)
    np.testing.assert_allclose(g1, g0, rtol=1e-4, atol=1e-6)
    assert float(jnp.abs(g0).max()) > 1e-3  # the gradient is not vacuous


def test_remat_must_be_a_bool():
    with pytest.raises(ValueError, match=r"EnvParams.remat = 1 is invalid"):
        gj.make_env_params(remat=1)
