"""A user's own updraft field needs only the field protocol (wind_ned,
updraft_bounds): make_env_params accepts it, SoaringEnv flies it, and
agents.evaluate_batch flies it in a batch, as it does the paper's field."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from flax import struct
from test_td3_helpers import tiny_config

import agents
from glider_jax import GaussianUpdraft, SoaringEnv, make_env_params


@struct.dataclass
class TwoThermals:
    """Two Gaussian thermals of w0 m/s at x = +-d m north (no validate method)."""

    w0: float = 4.0
    d: float = 60.0

    def wind_ned(self, pos_ned, t):
        up = sum(GaussianUpdraft(w0=self.w0, x_c=s * self.d).updraft(pos_ned)
                 for s in (-1.0, 1.0))
        zero = jnp.zeros_like(up)
        return jnp.stack([zero, zero, -up], axis=-1)

    def updraft_bounds(self):
        return GaussianUpdraft(w0=2 * self.w0).updraft_bounds()


def test_make_env_params_accepts_a_field_without_validate():
    params = make_env_params(updraft=TwoThermals())
    obs, state = SoaringEnv().reset(jax.random.PRNGKey(0), params)
    assert np.isfinite(np.asarray(obs)).all()


def test_a_field_without_wind_is_refused_by_name():
    with pytest.raises(ValueError, match="EnvParams.updraft = int has no wind_ned"):
        make_env_params(updraft=3)


@pytest.mark.slow
def test_evaluate_batch_flies_a_custom_field():
    """Two starts stacked (batch (2,)) in TwoThermals: returns equal those of
    each start flown alone, and differ from the paper's field."""
    env = SoaringEnv()
    cfg = tiny_config(obs_dim=None)
    init, _, _ = agents.make_train_chunks(cfg, env, env.default_params, 100)
    policy = agents.policy_of(jax.jit(init)(jax.random.PRNGKey(1)))
    starts = [make_env_params(updraft=TwoThermals(), start_x=x, start_y=20.0,
                              episode_steps=20) for x in (-50.0, 40.0)]
    stacked = jax.tree.map(lambda *xs: jnp.stack([jnp.asarray(x) for x in xs]),
                           *starts)
    key = jax.random.PRNGKey(2)
    both = agents.evaluate(policy, env, stacked, key, episodes=1, max_steps=20)
    assert both.shape == (2, 1)
    keys = jax.random.split(key, 2)
    for i, p in enumerate(starts):
        alone = agents.evaluate(policy, env, p, keys[i], episodes=1, max_steps=20)
        np.testing.assert_allclose(np.asarray(both[i]), np.asarray(alone), rtol=1e-5)
    paper = agents.evaluate(policy, env, starts[0].replace(updraft=GaussianUpdraft()),
                            keys[0], episodes=1, max_steps=20)
    assert abs(float(paper[0]) - float(both[0, 0])) > 1.0
