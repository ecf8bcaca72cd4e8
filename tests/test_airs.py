"""The one registry of air (sweeps.airs): every air can be trained in and flown
in, each keeps the key it always had, and training in an S5 condition
(glider_jax.ConditionEnv) flies that condition's air, a new random field each
episode, through auto-reset and a scan without recompiling."""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from glider_jax import ConditionEnv, SoaringEnv
from glider_jax.allen import AllenUpdraft
from glider_jax.real_air import RealAirEnv
from glider_jax.thermals import GedeonUpdraft
from glider_jax.varied_air import TYPICAL_CUE_NOISE, VariedAirEnv
from sweeps import airs, recipe
from sweeps.errors import UsageError
from sweeps.spec import EVAL_STARTS, StudySpec, eval_params, preset
from sweeps.stages import robust

#: The order S5's folders drew their air in (condition_key folds in the index):
#: committed folders (docs/*-run/robust) flew these keys, so none may move.
DRAWN_BEFORE_THE_REGISTRY = (
    "paper", "gedeon", "allen-100m", "allen-300m", "two-thermals", "four-thermals",
    "lean-power", "shear-log", "turbulence-light", "turbulence-moderate",
    "noise-low", "noise-high", "wind-2", "wind-4")


def test_no_air_changes_its_key():
    assert airs.NAMES[:len(DRAWN_BEFORE_THE_REGISTRY)] == DRAWN_BEFORE_THE_REGISTRY
    assert len(set(airs.NAMES)) == len(airs.NAMES)
    assert set(airs.AIRS) | set(airs.RETIRED_AIR_CONDITIONS) == set(airs.NAMES)
    assert airs.AIR_CONDITIONS == DRAWN_BEFORE_THE_REGISTRY[:12]


def test_an_unknown_air_is_refused_with_the_allowed_names():
    with pytest.raises(UsageError, match=r"--air 'storm' is unknown; allowed: "
                                         r"paper, varied, real, gedeon"):
        airs.air("storm", field="--air")
    with pytest.raises(ValueError, match="air = 'wind-2' is unknown"):
        StudySpec(air="wind-2")  # retired: flown by name, never trained in


def _spec(air: str, learner: str = "td3") -> StudySpec:
    return dataclasses.replace(preset("tiny"), air=air, learner=learner)


def test_every_air_builds_a_training_env_of_its_kind():
    kinds = {"paper": SoaringEnv, "varied": VariedAirEnv, "real": RealAirEnv}
    for name in airs.AIRS:
        env = recipe.training_env(_spec(name))
        assert type(env) is kinds.get(name, ConditionEnv), name
        if isinstance(env, ConditionEnv):
            assert env.changes is airs.air(name).changes
            assert env == recipe.training_env(_spec(name))  # jit's static arg


def test_every_air_flies_from_every_start():
    """Flown, each air gives valid EnvParams per start, the same for every
    pilot from a start (one key per start), including the drawn airs."""
    for name in airs.AIRS:
        entry = airs.air(name)
        key = robust.condition_key(0, name)
        a = robust.condition_params(entry, 2, ("tau",), key)
        b = robust.condition_params(entry, 2, ("tau", "a_w"), key)
        assert jax.tree.structure(a.updraft) == jax.tree.structure(b.updraft)
        for x, y in zip(jax.tree.leaves(a.updraft), jax.tree.leaves(b.updraft),
                        strict=True):
            np.testing.assert_array_equal(x, y)


def test_the_drawn_airs_fly_a_new_draw_per_start():
    for name in airs.DRAWN_AIRS:
        key = robust.condition_key(0, name)
        draws = [robust.condition_params(airs.air(name), s, (), key)
                 for s in range(len(EVAL_STARTS))]
        first = [np.asarray(leaf) for leaf in jax.tree.leaves(draws[0].updraft)]
        differs = [any(not np.array_equal(x, np.asarray(y)) for x, y in zip(
            first, jax.tree.leaves(d.updraft), strict=True)) for d in draws[1:]]
        assert any(differs), name


def test_training_in_an_s5_condition_flies_its_air():
    """Reset in allen-300m starts 300 m up in Allen's updraft; in gedeon and
    noise-low the episode holds Gedeon's field and the typical cue noise."""
    params = eval_params(EVAL_STARTS[0], ("tau",))
    key = jax.random.PRNGKey(3)
    env = recipe.training_env(_spec("allen-300m"))
    _, state = env.reset(key, params)
    assert isinstance(state.changes["updraft"], AllenUpdraft)
    assert float(-state.env.flight.pos_ned[2]) == pytest.approx(300.0)
    _, state = recipe.training_env(_spec("gedeon")).reset(key, params)
    assert isinstance(state.changes["updraft"], GedeonUpdraft)
    assert float(-state.env.flight.pos_ned[2]) == pytest.approx(
        float(params.start_altitude))
    _, state = recipe.training_env(_spec("noise-low")).reset(key, params)
    np.testing.assert_allclose(state.changes["cue_noise_std"], TYPICAL_CUE_NOISE,
                               rtol=1e-6)


def test_turbulent_training_draws_a_new_field_each_episode_in_one_trace():
    """Two envs vmapped through 130 steps of auto-reset under one scan (an
    episode is at most 100 steps, so each resets): the gust field changes at a
    reset, differs between the envs, and the step traces once for both keys."""
    env = recipe.training_env(_spec("turbulence-light"))
    params = eval_params(EVAL_STARTS[0], ("tau",))
    traces = []

    def episode(key):
        traces.append(1)
        _, state = env.reset(key, params)

        def step(state, k):
            _, state, *_ = env.step(k, state, jnp.zeros(2), params)
            return state, state.changes["updraft"].amp_cos[0, 0]
        return jax.lax.scan(step, state, jax.random.split(key, 130))

    run = jax.jit(jax.vmap(episode))
    keys = jax.random.split(jax.random.PRNGKey(0), 2)
    final, amp = run(keys)
    run(jax.random.split(jax.random.PRNGKey(1), 2))
    assert len(traces) == 1
    amp = np.asarray(amp)
    for series in amp:
        changes = np.flatnonzero(np.diff(series) != 0.0)
        assert len(changes) >= 1, "no new field after the episode's end"
    assert not np.array_equal(amp[0], amp[1])
    assert np.all(np.isfinite(np.asarray(final.env.flight.pos_ned)))


def test_shac_trains_in_an_s5_condition_with_its_memory():
    """SHAC's env: SmoothBreaks around ConditionEnv around CueMemory."""
    env = recipe.training_env(_spec("gedeon", learner="shac"))
    assert type(env.inner) is ConditionEnv
    assert type(env.inner.inner).__name__ == "CueMemory"
