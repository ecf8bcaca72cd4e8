"""SHAC (agents.shac): its gradient, targets, metrics, checkpoints and checks.

Most tests fly the small smooth cart of tests/shac_env.py (fast to compile); the
glider ones are marked slow.
"""

from __future__ import annotations

import chex
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import agents
from agents.shac import loop as shac
from agents.shac.config import SHACConfig
from tests.shac_env import CartEnv

SMALL = dict(total_steps=64, num_envs=4, horizon=8, log_interval=32,
             critic_epochs=2, critic_minibatches=2, actor_hidden=(8,),
             critic_hidden=(8,))


def _ctx_state(config: SHACConfig, env=None, key: int = 0):
    """(Ctx, fresh state), its networks in the default float type (float64
    under x64: flax initialises float32 params)."""
    env = env or CartEnv()
    ctx = shac.Ctx(config, env, env.default_params)
    state = shac.init_shac_state(ctx, jax.random.PRNGKey(key))
    wide = lambda t: jax.tree.map(  # noqa: E731
        lambda x: x.astype(jnp.result_type(float)), t)
    return ctx, state.replace(actor=wide(state.actor),
                              critic_target=wide(state.critic_target))


def _direction(tree, key):
    leaves, treedef = jax.tree.flatten(tree)
    keys = jax.random.split(key, len(leaves))
    return treedef.unflatten([jax.random.normal(k, x.shape, x.dtype)
                              for k, x in zip(keys, leaves, strict=True)])


# both slow (the default suite under 10 min on 2 cores); the env's own gradient
# check (tests/test_env_vmap_grad.py) stays in the default suite
@pytest.mark.slow
@pytest.mark.parametrize("noise", [0.0, 0.3])
def test_window_gradient_matches_central_differences(x64, noise):
    """d loss / d actor params along a random direction, by jax.grad through the
    window (env dynamics, smooth survival, critic bootstrap) and by central
    differences of the loss itself, agree."""
    cfg = SHACConfig(**SMALL, reward_scale=0.5, action_noise=noise,
                     survival_scale=2.0, critic="privileged")
    ctx, state = _ctx_state(cfg)
    state, draws = shac._draws(ctx, state)

    def loss(params):
        return shac.actor_loss(params, ctx, state, draws)[0]

    grad = jax.grad(loss)(state.actor)
    v = _direction(state.actor, jax.random.PRNGKey(3))
    analytic = sum(jnp.vdot(g, d) for g, d in zip(jax.tree.leaves(grad),
                                                  jax.tree.leaves(v), strict=True))
    eps = 1e-3  # smaller steps meet the loss's rounding (about 1e-10)
    shift = lambda s: jax.tree.map(lambda p, d: p + s * d, state.actor, v)  # noqa: E731
    numeric = (loss(shift(eps)) - loss(shift(-eps))) / (2 * eps)
    assert abs(float(analytic)) > 1e-3
    np.testing.assert_allclose(float(analytic), float(numeric), rtol=2e-5)


@pytest.mark.slow
def test_glider_window_gradient_matches_central_differences():
    """The same on the glider (SmoothBreaks(CueMemory(SoaringEnv))), one short
    window of 3 s: the simulator's gradient is what SHAC climbs."""
    pytest.importorskip("glider_jax")
    from glider_jax import SoaringEnv
    from glider_jax.memory import CueMemory
    from glider_jax.smooth_breaks import SmoothBreaks

    env = SmoothBreaks(CueMemory(SoaringEnv(), frames=2, last_action=False))
    with jax.enable_x64(True):
        cfg = SHACConfig(total_steps=6, num_envs=2, horizon=3, log_interval=6,
                         critic_minibatches=2, actor_hidden=(8,),
                         critic_hidden=(8,), reward_scale=0.01,
                         critic="privileged")
        ctx, state = _ctx_state(cfg, env)
        state, draws = shac._draws(ctx, state)
        loss = lambda p: shac.actor_loss(p, ctx, state, draws)[0]  # noqa: E731
        grad = jax.grad(loss)(state.actor)
        v = _direction(state.actor, jax.random.PRNGKey(5))
        analytic = sum(jnp.vdot(g, d) for g, d in zip(
            jax.tree.leaves(grad), jax.tree.leaves(v), strict=True))
        eps = 1e-3  # smaller steps meet the loss's rounding
        plus = jax.tree.map(lambda p, d: p + eps * d, state.actor, v)
        minus = jax.tree.map(lambda p, d: p - eps * d, state.actor, v)
        numeric = (loss(plus) - loss(minus)) / (2 * eps)
    assert abs(float(analytic)) > 1e-4
    np.testing.assert_allclose(float(analytic), float(numeric), rtol=1e-4)


def _lambda_return_by_hand(r, v, term, cut, gamma, lam, t):
    """G_t^lambda as the weighted mean of n-step returns: weights (1 - lam)
    lam^(n-1) for n < m and lam^(m-1) for the m-step return to the cut."""
    m = next(k for k in range(t, len(r)) if cut[k]) - t + 1
    n_step = []
    for n in range(1, m + 1):
        g = sum(gamma ** k * r[t + k] for k in range(n))
        boot = v[t + n - 1] * (1.0 - term[t + n - 1]) if n == m else v[t + n - 1]
        n_step.append(g + gamma ** n * boot)
    weights = [(1 - lam) * lam ** (n - 1) for n in range(1, m)] + [lam ** (m - 1)]
    return sum(w * g for w, g in zip(weights, n_step, strict=True))


def test_td_lambda_targets_match_a_hand_computation():
    """Two envs, six steps: env 0 terminates at step 2, env 1 is truncated at
    step 3 (bootstraps from its final state); the window's last step is cut."""
    r = np.array([[1.0, 0.5], [2.0, -1.0], [-3.0, 0.25], [0.5, 2.0], [1.5, 1.0],
                  [0.0, -0.5]])
    v = np.array([[4.0, 3.0], [5.0, 2.0], [9.0, 1.0], [2.0, 7.0], [1.0, 0.5],
                  [3.0, 6.0]])
    term = np.zeros_like(r)
    term[2, 0] = 1.0
    cut = np.zeros_like(r)
    cut[2, 0] = cut[3, 1] = 1.0
    cut[-1] = 1.0
    gamma, lam = 0.9, 0.7
    got = np.asarray(shac.td_lambda_targets(jnp.asarray(r), jnp.asarray(v),
                                            jnp.asarray(term), jnp.asarray(cut),
                                            gamma, lam))
    want = np.array([[_lambda_return_by_hand(r[:, e], v[:, e], term[:, e],
                                             cut[:, e], gamma, lam, t)
                      for e in range(2)] for t in range(6)])
    np.testing.assert_allclose(got, want, rtol=1e-6)
    # one entry worked out on paper: env 0, step 2 ends the episode: G = r = -3
    assert got[2, 0] == pytest.approx(-3.0)
    # env 1 at step 3 (truncated): r + gamma v_final = 2 + 0.9 * 7
    assert got[3, 1] == pytest.approx(2.0 + 0.9 * 7.0)


#: The batch the run tests share: two agents, vmapped over the key and a
#: numeric leaf (grad_clip: one that never clips, one that always does).
CLIPS = (1e3, 1e-6)
RUN = SHACConfig(**SMALL, critic="privileged", action_noise=0.1, stagger_steps=5)


@pytest.fixture(scope="module")
def trained():
    """The shared batch trained in two chunks of 32 env steps: a dict of keys,
    clips, the jitted chunk (chex.assert_max_traces: it raises if traced
    twice), the state after each chunk and the metrics of both (concatenated)."""
    env = CartEnv()

    def fns(clip):
        return agents.make_train_chunks(RUN.replace(grad_clip=clip), env,
                                        env.default_params, 32)

    def run_chunk(state, clip):
        return fns(clip)[1](state)

    init = jax.jit(jax.vmap(lambda k, c: fns(c)[0](k)))
    run = jax.jit(jax.vmap(chex.assert_max_traces(run_chunk, n=1)))
    keys = jax.random.split(jax.random.PRNGKey(0), 2)
    clips = jnp.array(CLIPS)
    first, m0 = run(init(keys, clips), clips)
    second, m1 = run(first, clips)
    metrics = {k: np.concatenate([np.asarray(m0[k]), np.asarray(m1[k])], axis=1)
               for k in m0}
    return {"clips": clips, "run": run, "first": first, "second": second,
            "metrics": metrics}


def test_short_run_is_finite_and_carries_clip_statistics(trained):
    """Every metric finite (mean_return where episodes ended), the gradient
    norms positive, the clipped share in [0, 1]: 0 for the agent whose clip is
    never reached, 1 for the one whose clip is tiny."""
    state, m = trained["second"], trained["metrics"]
    for name, x in m.items():
        assert x.shape == (2, 2), name
        if name != "mean_return":
            assert np.all(np.isfinite(x)), (name, x)
    assert np.all(m["grad_norm"] > 0)
    assert np.all(m["grad_norm_max"] >= m["grad_norm"])
    np.testing.assert_array_equal(m["clip_fraction"], [[0.0, 0.0], [1.0, 1.0]])
    assert np.all(m["nonfinite_windows"] == 0)
    assert np.all(np.asarray(state.step) == RUN.total_steps)
    assert all(np.all(np.isfinite(x)) for x in jax.tree.leaves(state.actor))


def test_a_chunk_compiles_once(trained):
    """The jitted chunk traced once: the second call, on the first's state,
    did not trace again (chex raised in the fixture otherwise) and jit holds
    one compiled program."""
    assert trained["run"]._cache_size() == 1


@pytest.mark.slow  # default suite under 10 min on 2 cores
def test_saved_policy_flies_through_evaluate_and_resumes(trained, tmp_path):
    """The batch after chunk 1, saved and restored: the same state; its policy
    flies through agents.evaluate as the live one does, as TD3's Policy type;
    the restored state's next chunk is the uninterrupted run's bit for bit; a
    TD3 config is refused."""
    env, state = CartEnv(), trained["first"]
    cfg = RUN  # grad_clip was mapped: the checkpoint records a concrete value
    agents.save_checkpoint(tmp_path / "ckpt", state, cfg, extra={"chunk": 0})
    assert agents.read_meta(tmp_path / "ckpt")["learner"] == "shac"
    back = agents.restore_checkpoint(tmp_path / "ckpt", cfg, env)
    chex.assert_trees_all_equal(state, back, strict=True)
    policy = agents.policy_of(back)
    assert isinstance(policy, agents.Policy)
    key = jax.random.PRNGKey(9)
    r_live = agents.evaluate(state, env, env.default_params, key, episodes=3)
    r_back = agents.evaluate(policy, env, env.default_params, key, episodes=3)
    assert r_back.shape == (2, 3)
    np.testing.assert_array_equal(np.asarray(r_live), np.asarray(r_back))
    resumed, _ = trained["run"](back, trained["clips"])  # no new trace (chex)
    chex.assert_trees_all_equal(resumed, trained["second"], strict=True)
    with pytest.raises(agents.CheckpointError, match="trained by shac"):
        agents.restore_checkpoint(tmp_path / "ckpt", agents.TD3Config(), env)


@pytest.mark.parametrize("field, value, allowed", [
    ("actor_lr", 0.0, "(0, inf)"),
    ("gamma", 1.5, "[0, 1]"),
    ("lam", 1.0, "[0, 1)"),
    ("grad_clip", -1.0, "(0, inf)"),
    ("target_alpha", float("nan"), "[0, 1)"),
    ("survival_scale", 0.0, "(0, inf)"),
    ("horizon", 0, "integers >= 1"),
    ("num_envs", 2.5, "an integer"),
    ("critic_minibatches", 3, "a divisor of num_envs x horizon = 32"),
    ("log_interval", 48, "a multiple of num_envs x horizon = 32"),
    ("total_steps", 100, "a multiple of log_interval = 32"),
    ("critic", "twin", "'symmetric' or 'privileged'"),
    ("lr_final_fraction", 2.0, "None or a number in (0, 1]"),
    ("actor_hidden", (8, 0), "a tuple of positive integers"),
    ("remat", 1, "True or False"),
])
def test_bad_config_refused_with_one_line_naming_the_field(field, value, allowed):
    base = dict(SMALL, total_steps=64, log_interval=32)
    cfg = SHACConfig(**{**base, field: value})
    with pytest.raises(ValueError) as err:
        agents.make_train(cfg, CartEnv(), CartEnv().default_params)
    text = str(err.value)
    assert "\n" not in text
    assert text.startswith(f"SHACConfig.{field} = {value!r} is invalid")
    assert text.endswith(f"allowed: {allowed}")


def test_privileged_critic_needs_the_env_to_have_one():
    from tests.pendulum_env import PendulumEnv

    cfg = SHACConfig(**SMALL, critic="privileged")
    with pytest.raises(ValueError, match=r"^SHACConfig.critic = 'privileged'"):
        agents.validate_config(cfg, PendulumEnv(), PendulumEnv().default_params)


def test_works_with_actor_memory_and_privileged_critic():
    """CueMemory (the study's actor memory) around the cart, privileged critic:
    the critic sees the cart's critic observation and the memory."""
    from glider_jax.memory import CueMemory

    env = CueMemory(CartEnv(), frames=2, last_action=False)
    cfg = SHACConfig(**SMALL, critic="privileged")
    state, m = jax.jit(agents.make_train(cfg, env, env.default_params))(
        jax.random.PRNGKey(0))
    assert state.obs.shape == (cfg.num_envs, 6)
    assert state.critic_scaling.obs_offset.shape == (3 + 4,)
    assert np.all(np.isfinite(np.asarray(m["actor_loss"])))


def test_train_command_records_the_learner():
    """glider-sweep train --learner shac: the spec (and so the manifest) says
    shac, with SHAC's budget; TD3 stays the default."""
    import argparse

    from sweeps.cli.train import train_spec
    from sweeps.recipe import learner_config
    from sweeps.spec import SHAC_STEPS, StudySpec
    from sweeps.storage.schema import migrate_spec

    def args(**kw):
        base = dict(cues="tau,V_w", seeds=2, steps=None, train_start=None,
                    critic=None, air=None, update_every=None, memory_frames=None,
                    train_heading_spread_deg=None, learner=None, snapshot=None)
        return argparse.Namespace(**{**base, **kw})

    spec = train_spec(args(learner="shac"))
    assert spec.to_dict()["learner"] == "shac"
    assert spec.total_steps == SHAC_STEPS
    assert isinstance(learner_config(spec), agents.SHACConfig)
    assert StudySpec.from_dict(spec.to_dict()) == spec
    assert train_spec(args()).learner == "td3"
    legacy = {k: v for k, v in train_spec(args()).to_dict().items()
              if k != "learner"}
    assert StudySpec.from_dict(migrate_spec(legacy, version=1)).learner == "td3"


@pytest.mark.slow
def test_train_command_with_shac_then_evaluate(tmp_path, capsys):
    """glider-sweep train --learner shac: two tau + V_w agents, 8 windows each;
    the manifest and the saved agents say shac; glider-sweep evaluate flies them
    unchanged; a resume of the finished run changes nothing."""
    import csv
    import json

    from sweeps.cli import main
    from sweeps.recipe import STUDY_SHAC
    from sweeps.spec import EVAL_STARTS

    run = tmp_path / "shac"
    assert main(["train", "--cues", "tau,V_w", "--seeds", "2", "--steps", "8192",
                 "--learner", "shac", "--out", str(run)]) == 0
    manifest = json.loads((run / "manifest.json").read_text())
    assert manifest["spec"]["learner"] == "shac"
    meta = json.loads((run / "agents" / "agents.json").read_text())
    assert meta["config"]["num_envs"] == STUDY_SHAC["num_envs"]
    out = tmp_path / "e.csv"
    assert main(["evaluate", str(run), "--out", str(out)]) == 0
    rows = list(csv.DictReader(out.open()))
    assert len(rows) == 2 * len(EVAL_STARTS)
    assert all(np.isfinite(float(r["R"])) for r in rows)
    assert main(["train", "--resume", str(run)]) == 0


def test_glider_break_margins_are_zero_on_the_envelope():
    """glider_jax.smooth_breaks: each margin is 0 on its break boundary and in
    units of its scale inside; SmoothBreaks is the inner env otherwise."""
    from glider_jax import SoaringEnv
    from glider_jax.cues import CUE, NUM_CUES
    from glider_jax.memory import CueMemory
    from glider_jax.smooth_breaks import SCALE_ALPHA, SmoothBreaks, break_margins

    env = SmoothBreaks(CueMemory(SoaringEnv(), frames=2, last_action=False))
    p = env.default_params
    cues = np.zeros(NUM_CUES)
    cues[CUE.alpha] = p.max_alpha - 2 * SCALE_ALPHA
    info = {"altitude": jnp.asarray(p.min_altitude + 10.0),
            "airspeed": jnp.asarray(p.min_airspeed), "cues_si": jnp.asarray(cues)}
    m = np.asarray(break_margins(p, info))
    np.testing.assert_allclose(m, [2.0, 0.0, p.max_airspeed - p.min_airspeed, 2.0],
                               rtol=1e-6, atol=1e-6)
    assert agents.has_break_margins(env) and not agents.has_break_margins(env.inner)
    assert agents.has_critic_observation(env)
    assert env == SmoothBreaks(CueMemory(SoaringEnv(), frames=2, last_action=False))
    assert hash(env) == hash(SmoothBreaks(CueMemory(SoaringEnv(), 2, False)))
    assert env.observation_space(p).shape == env.inner.observation_space(p).shape
