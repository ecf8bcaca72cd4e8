"""One TD3 update from a known state against a hand computation (eqs. 7-11).

The reference is written here in NumPy (float64) from the TD3 paper (Fujimoto et
al. 2018) and the Flax parameter layout: a ReLU MLP with a tanh head for the
actor, two Q heads on concat(obs, action), observations normalised by the
pendulum's bounds (cos, sin in [-1, 1], thdot in [-8, 8]). The target networks
are perturbed away from the online ones and the target-smoothing draws are large
enough that the noise clip acts, so that neither can hide a wrong target. The
last test checks that the training loop stores a termination (CountEnv) with its
final observation and the flag eq. 8 reads.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from test_td3_helpers import ENV, PARAMS, CountEnv, tiny_config

from agents.spaces import make_scaling
from agents.td3.loop import ActionDraws, _env_step
from agents.td3.replay import Transition, replay_gather, replay_init
from agents.td3.update import Nets, actor_update, critic_update, init_state, td_target

GAMMA, TAU = 0.9, 0.2
POLICY_NOISE, NOISE_CLIP = 0.2, 0.5
#: Standard-normal target-smoothing draws: 0.2 * eps beyond +-0.5 for |eps| > 2.5.
EPS = np.array([0.5, -3.5, -4.0, -0.3, 2.8, -3.0, 1.0, -2.0])[:, None]
B = EPS.shape[0]
OBS_HIGH = np.array([1.0, 1.0, 8.0])  # PendulumEnv's observation bounds


def _np(tree):
    return jax.tree.map(lambda x: np.asarray(x, np.float64), tree)


def mlp(layers, x, xp=np):
    """ReLU MLP: layers = [(kernel, bias), ...], linear last layer; xp = np or jnp."""
    for kernel, bias in layers[:-1]:
        x = xp.maximum(x @ kernel + bias, 0.0)
    kernel, bias = layers[-1]
    return x @ kernel + bias


def _layers(params, head=None):
    dense = params["params"]["MLP_0"]
    out = []
    for i in range(len(dense)):
        k, b = dense[f"Dense_{i}"]["kernel"], dense[f"Dense_{i}"]["bias"]
        out.append((k, b) if head is None else (k[head], b[head]))
    return out


def ref_actor(params, obs):
    """pi(o) = tanh(MLP(o / obs_high)), (B, 1)."""
    return np.tanh(mlp(_layers(_np(params)), obs / OBS_HIGH))


def ref_q(params, obs, action, head):
    """Q_head(o, a) = MLP([o / obs_high, a]), (B,)."""
    x = np.concatenate([obs / OBS_HIGH, action], axis=-1)
    return mlp(_layers(_np(params), head), x)[:, 0]


def ref_target(state, batch, clip_noise=True):
    """y = r + gamma (1 - term) min_i Q'_i(o', clip(pi'(o') + clip(0.2 eps)))."""
    noise = POLICY_NOISE * EPS
    if clip_noise:
        noise = np.clip(noise, -NOISE_CLIP, NOISE_CLIP)
    a_next = np.clip(ref_actor(state.actor_target, batch["next_obs"]) + noise,
                     -1.0, 1.0)
    q = np.minimum(ref_q(state.critic_target, batch["next_obs"], a_next, 0),
                   ref_q(state.critic_target, batch["next_obs"], a_next, 1))
    not_done = 1.0 - batch["terminated"].astype(np.float64)
    return batch["reward"] + GAMMA * not_done * q


def ref_critic_loss(critic, batch, y):
    """Eq. 9 summed over both heads: sum_i mean_B (Q_i(o, a) - y)^2."""
    return sum(np.mean((ref_q(critic, batch["obs"], batch["action"], i) - y) ** 2)
               for i in (0, 1))


def _draw_like(shapes, rng):
    """NumPy draws shaped like a params tree: LeCun-normal kernels (std
    1 / sqrt(fan_in), Flax's default) and biases of std 0.1."""
    def draw(path, sd):
        std = 1.0 / np.sqrt(sd.shape[-2]) if path[-1].key == "kernel" else 0.1
        return jnp.asarray(rng.normal(0.0, std, sd.shape), jnp.float32)

    return jax.tree_util.tree_map_with_path(draw, shapes)


def _perturbed(tree, rng, scale=0.3):
    return jax.tree.map(lambda x: x + jnp.asarray(rng.normal(0.0, scale, x.shape),
                                                  jnp.float32), tree)


def _setup(lr):
    """A TrainState with NumPy-drawn nets and targets != online (no PRNG compile:
    the structure comes from eval_shape of init_state) and a batch of 8."""
    cfg = tiny_config(gamma=GAMMA, tau=TAU, policy_noise=POLICY_NOISE,
                      noise_clip=NOISE_CLIP, learning_rate=lr)
    nets = Nets(cfg, 1)
    shapes = jax.eval_shape(lambda k: init_state(cfg, nets, ENV, PARAMS, k),
                            jax.random.PRNGKey(0))
    rng = np.random.default_rng(11)
    actor, critic = _draw_like(shapes.actor, rng), _draw_like(shapes.critic, rng)
    state = jax.tree.map(lambda sd: jnp.zeros(sd.shape, sd.dtype), shapes).replace(
        actor=actor, critic=critic, actor_target=_perturbed(actor, rng, 0.1),
        critic_target=_perturbed(critic, rng),
        actor_opt=nets.actor_tx.init(actor), critic_opt=nets.critic_tx.init(critic),
        scaling=make_scaling(ENV.observation_space(PARAMS),
                             ENV.action_space(PARAMS), True))
    rng = np.random.default_rng(5)
    th = rng.uniform(-np.pi, np.pi, (2, B))
    thdot = rng.uniform(-8.0, 8.0, (2, B))
    obs, next_obs = (np.stack([np.cos(t), np.sin(t), d], axis=1)
                     for t, d in zip(th, thdot, strict=True))
    batch = {"obs": obs, "next_obs": next_obs,
             "action": rng.uniform(-1.0, 1.0, (B, 1)),
             "reward": rng.uniform(-3.0, 0.0, B),
             "terminated": np.arange(B) % 3 == 0}
    jbatch = Transition(**{k: jnp.asarray(v, jnp.bool_ if k == "terminated"
                                          else jnp.float32)
                           for k, v in batch.items()})
    return cfg, nets, state, batch, jbatch


@pytest.fixture(scope="module")
def setup():
    return _setup(1e-4)


def test_targets_are_perturbed_and_the_noise_clip_acts(setup):
    """Controls: the checks below would see a target equal to the online nets
    or unclipped noise (the reference changes by far more than its tolerance)."""
    _, _, state, batch, _ = setup
    diff = jax.tree.map(lambda a, b: float(jnp.max(jnp.abs(a - b))), state.actor,
                        state.actor_target)
    assert min(jax.tree.leaves(diff)) > 0.05
    gap = np.abs(ref_target(state, batch) - ref_target(state, batch, False))
    assert np.sum(gap > 1e-2) == 4
    assert np.sum(np.abs(POLICY_NOISE * EPS) > NOISE_CLIP) == 4


def test_td_target_matches_the_hand_computation(setup):
    """Eqs. 7-8 with target nets != online nets, clipped noise, terminations."""
    cfg, nets, state, batch, jbatch = setup
    target = jax.jit(lambda st, b, e: td_target(cfg, nets, st, b, None, e))
    y = np.asarray(target(state, jbatch, jnp.asarray(EPS, jnp.float32)))
    expected = ref_target(state, batch)
    np.testing.assert_allclose(y, expected, rtol=1e-5, atol=1e-5)
    # Terminated rows are the reward alone; the others carry a real bootstrap.
    term = batch["terminated"]
    np.testing.assert_allclose(y[term], batch["reward"][term], rtol=1e-6)
    assert np.min(np.abs(expected - batch["reward"])[~term]) > 1e-3


def test_critic_step_is_eq_9_and_descends_it(setup):
    """critic_update reports eq. 9's loss to the hand target and one small Adam
    step lowers it; each parameter moves against its hand-computed gradient."""
    cfg, nets, state, batch, jbatch = setup
    y = ref_target(state, batch)
    update = jax.jit(lambda st, b, e: critic_update(cfg, nets, st, b, None, e))
    new, info = update(state, jbatch, jnp.asarray(EPS, jnp.float32))
    before = ref_critic_loss(state.critic, batch, y)
    np.testing.assert_allclose(float(info.critic_loss), before, rtol=1e-5)
    assert ref_critic_loss(new.critic, batch, y) < before
    # Adam's first step is -lr g / (|g| + 1e-8): the sign of each move is -sign(g).
    def loss(critic):  # eq. 9 again, in jnp (float32) for its gradient
        x = jnp.asarray(np.concatenate([batch["obs"] / OBS_HIGH, batch["action"]],
                                       axis=-1), jnp.float32)
        return sum(jnp.mean((mlp(_layers(critic, i), x, jnp)[:, 0]
                             - jnp.asarray(y, jnp.float32)) ** 2) for i in (0, 1))

    _assert_moves_against(jax.jit(jax.grad(loss))(state.critic), state.critic,
                          new.critic, cfg.learning_rate)


def _assert_moves_against(grad, old, new, lr):
    for g, a, b in zip(jax.tree.leaves(grad), jax.tree.leaves(old),
                       jax.tree.leaves(new), strict=True):
        g, step = np.asarray(g), np.asarray(b, np.float64) - np.asarray(a)
        big = np.abs(g) > 1e-4
        np.testing.assert_allclose(step[big], -lr * np.sign(g[big]), rtol=1e-2)
        assert np.all(np.abs(step) <= lr * 1.01)


def test_actor_step_raises_q1_and_blends_the_targets(setup):
    """Eq. 10: a small actor step raises mean Q1(o, pi(o)) (online critic);
    eq. 11: every target leaf is tau * online_new + (1 - tau) * target_old."""
    cfg, nets, state, batch, _ = setup
    obs = jnp.asarray(batch["obs"], jnp.float32)
    new, loss = jax.jit(lambda st, o: actor_update(cfg, nets, st, o))(state, obs)

    def q1(actor):
        return np.mean(ref_q(state.critic, batch["obs"],
                             ref_actor(actor, batch["obs"]), 0))

    gain = q1(new.actor) - q1(state.actor)
    assert gain > 0.0, gain
    np.testing.assert_allclose(float(loss), -q1(state.actor), rtol=1e-5)

    def loss(actor):  # eq. 10 in jnp (float32), for its gradient
        o = jnp.asarray(batch["obs"] / OBS_HIGH, jnp.float32)
        a = jnp.tanh(mlp(_layers(actor), o, jnp))
        return -jnp.mean(mlp(_layers(state.critic, 0),
                             jnp.concatenate([o, a], axis=-1), jnp))

    _assert_moves_against(jax.jit(jax.grad(loss))(state.actor), state.actor,
                          new.actor, cfg.learning_rate)
    # Exact Polyak blends, leaf by leaf (the critic is not changed by this step).
    for target_new, online, target_old in (
            (new.actor_target, new.actor, state.actor_target),
            (new.critic_target, new.critic, state.critic_target)):
        for t, o, t0 in zip(jax.tree.leaves(target_new), jax.tree.leaves(online),
                            jax.tree.leaves(target_old), strict=True):
            expected = TAU * np.asarray(o, np.float64) + (1 - TAU) * np.asarray(t0)
            np.testing.assert_allclose(np.asarray(t), expected, rtol=1e-5,
                                       atol=1e-6)
    for a, b in zip(jax.tree.leaves(new.critic), jax.tree.leaves(state.critic),
                    strict=True):
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))


def test_stored_terminations_keep_their_final_obs():
    """The training loop's env step on CountEnv (terminates when its counter
    reaches 5, then resets to 0): the stored transitions are (t, t + 1) with
    terminated exactly where t + 1 = 5, so eq. 8 sees the termination (its
    next observation bootstraps nothing: the replay keeps no final there)."""
    env = CountEnv()
    cfg = tiny_config(learning_starts=100, reward_scale=0.5)
    nets = Nets(cfg, 2)
    shapes = jax.eval_shape(lambda k: init_state(cfg, nets, env, env.default_params,
                                                 k), jax.random.PRNGKey(0))
    obs0, env_state = env.reset(None, env.default_params)
    state = jax.tree.map(lambda sd: jnp.zeros(sd.shape, sd.dtype), shapes).replace(
        actor=_draw_like(shapes.actor, np.random.default_rng(0)),
        scaling=make_scaling(env.observation_space(None), env.action_space(None),
                             True),
        buffer=replay_init(cfg.replay_capacity, 12, 2), env_state=env_state,
        obs=obs0)
    draws = ActionDraws(uniform=jnp.zeros(2), explore=jnp.zeros(2))

    @jax.jit
    def run(state):
        def body(s, _):
            return _env_step(cfg, nets, env, env.default_params, s, draws,
                             jax.random.PRNGKey(0))[0], None

        return jax.lax.scan(body, state, None, length=12)[0]

    b = jax.tree.map(np.asarray, replay_gather(run(state).buffer, jnp.arange(12)))
    t = np.arange(12) % 5
    np.testing.assert_array_equal(b.obs[:12, 0], t)
    going = t + 1 != 5
    np.testing.assert_array_equal(b.next_obs[:12, 0][going], (t + 1)[going])
    np.testing.assert_array_equal(b.terminated[:12], t + 1 == 5)
    np.testing.assert_array_equal(b.reward[:12], 0.5)  # 1 per step, scaled


def test_lr_final_fraction_falls_linearly_over_the_updates():
    """TD3Config.lr_final_fraction: Adam's step size goes from learning_rate to
    that fraction of it over the critic's updates (total - warm-up) and the
    actor's (a policy_delay-th of them); None keeps it constant."""
    import optax

    import agents
    from agents.td3.update import _rate

    config = agents.TD3Config(total_steps=4000, learning_starts=1000,
                              learning_rate=1e-3, lr_final_fraction=0.1)
    critic = _rate(config, 3000)
    assert float(critic(0)) == pytest.approx(1e-3)
    assert float(critic(1500)) == pytest.approx(0.55e-3)
    assert float(critic(3000)) == pytest.approx(1e-4)
    # one Adam step of a unit gradient moves a parameter by about the step size
    tx = optax.adam(critic)
    state = tx.init(jnp.zeros(()))
    for _ in range(3000):
        step, state = tx.update(jnp.ones(()), state)
    # the 3000th update steps with the rate at count 2999 (optax counts from 0)
    assert float(step) == pytest.approx(-float(critic(2999)), rel=1e-4)
    assert float(critic(2999)) == pytest.approx(1e-4 + 9e-4 / 3000, rel=1e-6)
    assert _rate(config.replace(lr_final_fraction=None), 3000) == 1e-3
    with pytest.raises(ValueError, match="lr_final_fraction = 0.0"):
        agents.validate_config(config.replace(lr_final_fraction=0.0), ENV, PARAMS)
