"""TD3 training loop: chunking, vmapping, tracing, targets, config checks, memory."""

from __future__ import annotations

import chex
import jax
import jax.numpy as jnp
import numpy as np
import pytest
from pendulum_env import Box
from test_td3_helpers import ENV, PARAMS, CountEnv, tiny_config

import agents
from agents.checkpoint import abstract_state
from agents.spaces import make_scaling
from agents.td3.replay import Transition, replay_gather
from agents.td3.update import Nets, init_state, td_target

GIB = 1024**3


@pytest.fixture(scope="module")
def chunked_and_single():
    """One jitted scan vs init + 4 jitted chunks; the jitted chunk (last) may
    trace once only: chex.assert_max_traces raises on a second trace."""
    cfg = tiny_config()
    key = jax.random.PRNGKey(3)
    single = jax.jit(agents.make_train(cfg, ENV, PARAMS))(key)
    init, run_chunk, n_chunks = agents.make_train_chunks(cfg, ENV, PARAMS, 100)
    chunk = jax.jit(chex.assert_max_traces(run_chunk, n=1))
    state, rows = jax.jit(init)(key), []
    for _ in range(n_chunks):
        state, m = chunk(state)
        rows.append(m)
    metrics = jax.tree.map(lambda *x: jnp.concatenate(x), *rows)
    return single, (state, metrics), n_chunks, chunk


def test_chunked_run_is_bit_identical_to_one_scan(chunked_and_single):
    (s1, m1), (s2, m2), n_chunks, _ = chunked_and_single
    assert n_chunks == 4
    assert int(s1.step) == 400 and m1["episodes"].shape == (4,)
    chex.assert_trees_all_equal(s1, s2, strict=True)  # structure, dtypes, bits
    chex.assert_trees_all_equal(m1, m2, strict=True)


def test_run_chunk_traced_once(chunked_and_single):
    """The four chunks (each a state of new values) ran through one trace
    (chex raised in the fixture otherwise) and one compiled program."""
    chunk = chunked_and_single[3]
    assert chunk._cache_size() == 1


def test_training_changes_params_and_targets_lag(chunked_and_single):
    (s, m), _, _, _ = chunked_and_single
    s0 = init_state(tiny_config(), Nets(tiny_config(), 1), ENV, PARAMS,
                    jax.random.PRNGKey(3))
    k = lambda p: p["params"]["MLP_0"]["Dense_0"]["kernel"]  # noqa: E731
    assert not np.allclose(k(s.actor), k(s0.actor))
    assert not np.allclose(k(s.actor), k(s.actor_target))
    # 300 learning steps of 400: warm-up without updates, then one per step
    np.testing.assert_array_equal(m["critic_updates"], [0, 100, 100, 100])
    assert np.isnan(m["critic_loss"][0]) and np.all(np.isfinite(m["critic_loss"][1:]))


def test_policy_delay_two_critic_updates_per_actor_update(chunked_and_single):
    """Adam's own step counters: one critic update per env step after the 100
    warm-up steps, one actor (and target) update per policy_delay = 2 of them."""
    (s, _), _, _, _ = chunked_and_single
    cfg = tiny_config()
    n_critic = cfg.total_steps - cfg.learning_starts
    assert int(s.critic_opt[0].count) == n_critic == 300
    assert int(s.actor_opt[0].count) == n_critic // cfg.policy_delay == 150


def _assert_close(a, b) -> None:
    chex.assert_trees_all_close(a, b, rtol=1e-4, atol=1e-5)


def test_vmap_over_keys_matches_individual_runs(chunked_and_single):
    (alone, m_alone), _, _, _ = chunked_and_single
    keys = jnp.stack([jax.random.PRNGKey(7), jax.random.PRNGKey(3)])
    batched, m = jax.jit(jax.vmap(agents.make_train(tiny_config(), ENV, PARAMS)))(keys)
    one = jax.tree.map(lambda x: x[1], batched)
    # vmapped matmuls may round differently in the last bit: compare closely
    _assert_close(one.buffer, alone.buffer)
    _assert_close(one.actor, alone.actor)
    _assert_close(one.critic_target, alone.critic_target)
    assert not np.allclose(batched.buffer.obs[0], batched.buffer.obs[1])


@pytest.mark.slow  # 12 s; keeps the default suite under 10 min
def test_vmap_over_hyperparameters_matches_individual_runs():
    cfgs = [tiny_config(total_steps=200, learning_rate=lr, tau=t)
            for lr, t in ((1e-3, 0.01), (3e-4, 0.005))]
    key = jax.random.PRNGKey(1)

    def run(c):
        return agents.make_train(c, ENV, PARAMS)(key)[0]

    batched = jax.jit(jax.vmap(run))(agents.stack_configs(cfgs))
    single = jax.jit(run)  # config leaves traced: one compile for both
    for i, cfg in enumerate(cfgs):
        alone = single(jax.tree.map(jnp.float32, cfg))
        _assert_close(jax.tree.map(lambda x, i=i: x[i], batched.critic), alone.critic)
    d = lambda s: s.actor["params"]["MLP_0"]["Dense_0"]["kernel"]  # noqa: E731
    assert not np.allclose(d(batched)[0], d(batched)[1])


def test_termination_stops_bootstrap_truncation_does_not():
    cfg = tiny_config(gamma=0.9, policy_noise=0.0)
    nets = Nets(cfg, 1)
    state = init_state(cfg, nets, ENV, PARAMS, jax.random.PRNGKey(0))
    next_obs = jnp.array([[1.0, 0.0, 0.5], [1.0, 0.0, 0.5]])
    batch = Transition(obs=None, action=None, next_obs=next_obs,
                       reward=jnp.array([2.0, 2.0]),
                       terminated=jnp.array([True, False]))
    y = td_target(cfg, nets, state, batch, jax.random.PRNGKey(1))
    a = nets.actor.apply(state.actor_target, state.scaling.obs(next_obs))
    q = nets.critic.apply(state.critic_target, state.scaling.obs(next_obs), a)
    np.testing.assert_allclose(y[0], 2.0)
    np.testing.assert_allclose(y[1], 2.0 + 0.9 * q[:, 1].min(), rtol=1e-6)
    assert abs(float(q[:, 1].min())) > 1e-4


def test_buffer_stores_final_obs_at_truncation(chunked_and_single):
    """Each step once: within an episode a step's next observation is the next
    step's; at the truncation (step 199) the pre-reset final one, which the
    pendulum's dynamics link to the step's own observation."""
    (s, _), _, _, _ = chunked_and_single
    assert int(s.buffer.size) == 400 and int(s.buffer.lost_finals) == 0
    b = jax.tree.map(np.asarray, replay_gather(s.buffer, jnp.arange(400)))
    assert not np.any(b.terminated)
    cont = np.abs(b.next_obs[:399] - b.obs[1:400]).max(axis=1)
    assert np.all(cont[:199] == 0) and np.all(cont[200:399] == 0)
    assert cont[199] > 0  # the step that truncated: next_obs is not the reset obs
    th = np.arctan2(b.next_obs[199, 1], b.next_obs[199, 0])
    th_prev = np.arctan2(b.obs[199, 1], b.obs[199, 0])
    dth = (th - th_prev + np.pi) % (2 * np.pi) - np.pi
    np.testing.assert_allclose(dth, b.next_obs[199, 2] * 0.05, atol=1e-4)


BAD = [
    (dict(batch_size=600), "batch_size", "600", "at most buffer_size = 500"),
    (dict(learning_rate=-1e-3), "learning_rate", "-0.001", "(0, inf)"),
    (dict(policy_delay=0), "policy_delay", "0", ">= 1"),
    (dict(tau=0.0), "tau", "0.0", "(0, 1]"),
    (dict(tau=1.5), "tau", "1.5", "(0, 1]"),
    (dict(gamma=1.2), "gamma", "1.2", "[0, 1]"),
    (dict(obs_dim=12), "obs_dim", "12", "3"),
    (dict(action_dim=2), "action_dim", "2", "1"),
    (dict(total_steps=450), "total_steps", "450", "multiple of log_interval"),
    (dict(learning_starts=5000), "learning_starts", "5000", "[0, 400]"),
]


@pytest.mark.parametrize(("kw", "field", "value", "allowed"), BAD)
def test_bad_config_raises_before_compiling(kw, field, value, allowed):
    cfg = tiny_config(**kw)
    with pytest.raises(ValueError) as err:
        agents.make_train(cfg, ENV, PARAMS)  # raises here, before any tracing
    msg = str(err.value)
    assert f"TD3Config.{field} = {value}" in msg and allowed in msg, msg


class _VectorRewardEnv(CountEnv):
    """CountEnv whose step returns its reward as shape (1,), against the contract."""

    def step(self, key, state, action, params):
        obs, s, r, term, trunc, info = super().step(key, state, action, params)
        return obs, s, jnp.reshape(r, (1,)), term, trunc, info


def test_a_misshapen_env_step_fails_at_trace_time_naming_it():
    """chex's shape checks at the env boundary: tracing (no compile) stops at
    the first step, naming the env and what must be scalar."""
    env = _VectorRewardEnv()
    train = agents.make_train(tiny_config(), env, env.default_params)
    with pytest.raises(AssertionError, match=r"_VectorRewardEnv.step's reward, "
                                             "terminated, truncated must be scalars"):
        jax.eval_shape(train, jax.random.PRNGKey(0))
    jax.eval_shape(agents.make_train(tiny_config(), CountEnv(),
                                     CountEnv.default_params), jax.random.PRNGKey(0))


def test_bad_chunk_steps_raise():
    with pytest.raises(ValueError, match="chunk_steps = 150"):
        agents.make_train_chunks(tiny_config(), ENV, PARAMS, 150)


def test_obs_normalisation_uses_finite_bounds_only():
    obs_space = Box(jnp.array([-1.0, 0.0, -jnp.inf]), jnp.array([1.0, 100.0, 5.0]),
                    (3,))
    sc = make_scaling(obs_space, Box(-2.0, 2.0, (1,)), normalize_obs=True)
    np.testing.assert_allclose(sc.obs(jnp.array([0.5, 100.0, 7.0])), [0.5, 1.0, 7.0])
    np.testing.assert_allclose(sc.action(jnp.array([-1.0, 0.0, 1.0])), [-2, 0, 2])
    off = make_scaling(obs_space, Box(-2.0, 2.0, (1,)), normalize_obs=False)
    np.testing.assert_allclose(off.obs(jnp.array([0.5, 100.0, 7.0])), [0.5, 100, 7])


def test_default_buffer_fits_84_and_819_agents_in_24_gib():
    cfg = agents.TD3Config(total_steps=50_000)
    cap = cfg.replay_capacity
    assert cap == 50_000  # min(buffer_size 100k, total_steps)
    per_buffer = agents.replay_nbytes(cap, 12, 2)
    # per slot (cap + 1): obs 12 float32, action 2 float32, reward float32,
    # uint8 flags, int32 final slot; per final (cap // 16 + 1): obs, int32 step;
    # three int32 counters
    finals = cap // 16 + 1
    assert per_buffer == (cap + 1) * (12 * 4 + 2 * 4 + 4 + 1 + 4) + finals * (
        12 * 4 + 4) + 3 * 4
    env = CountEnv()
    like = abstract_state(cfg, env, env.default_params, ())
    per_agent = sum(x.size * x.dtype.itemsize for x in jax.tree.leaves(like))
    assert per_buffer < per_agent < per_buffer * 1.1  # the rest: nets and Adam
    for n in (84, 819):
        assert n * per_agent < 24 * GIB, (n, n * per_agent / GIB)
    # a row per buffer_size holding obs and next_obs (the layout before each
    # step was stored once) took more than three times as much
    assert 3 * per_buffer < cfg.buffer_size * (24 * 4 + 2 * 4 + 4 + 1)
