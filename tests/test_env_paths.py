"""SoaringEnv paths the contract tests leave out.

- auto-reset after a termination (the contract test covers truncation only);
- a non-finite reward: zeroed and terminating, the state reset;
- a batch of EnvParams with one bad member is refused, naming field and value;
- a cue_mask entry other than 0 or 1 is refused before anything compiles;
- masking changes only the observation: the same actions give the same states
  and rewards whatever the mask and the fixed values.

Expected values are the reset state (EnvParams' start, paper section 2.3.4) and
the masking rule of docs/study.md (a masked cue shows its fixed value), not outputs of
the code under test.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from test_bad_input import CompileCounter

import glider_jax
from glider_jax import Airframe, EnvParams, GaussianUpdraft, SoaringEnv
from glider_jax.env import EnvState

DEG = np.pi / 180.0
KEY = jax.random.PRNGKey(0)
ENV = SoaringEnv()


@pytest.fixture(scope="module")
def step():
    """jit(SoaringEnv.step) (auto-reset), float32, one glider."""
    return jax.jit(ENV.step)


def _glide(altitude: float) -> EnvState:
    """The 10 m/s still-air trim at ``altitude`` m, far from the updraft."""
    flight, _ = glider_jax.trim_glide(10.0)
    flight = jax.tree.map(lambda a: a.astype(jnp.float32), flight)
    flight = flight.replace(pos_ned=jnp.array([300.0, 300.0, -altitude],
                                              jnp.float32))
    return EnvState(flight=flight, integral=jnp.zeros(2, jnp.float32),
                    step=jnp.asarray(7, jnp.int32))


def _trim_action(params) -> jax.Array:
    theta = float(glider_jax.trim_glide(10.0)[0].euler[1])
    return jnp.array([theta / params.pitch_limit, 0.0], jnp.float32)


def _assert_is_the_start(params, obs, state) -> None:
    """obs and state equal a fresh reset's (the fixed start of EnvParams)."""
    obs0, state0 = ENV.reset(KEY, params)
    np.testing.assert_allclose(np.asarray(obs), np.asarray(obs0), rtol=1e-6,
                               atol=1e-6)
    for a, b in zip(jax.tree.leaves(state), jax.tree.leaves(state0), strict=True):
        np.testing.assert_allclose(np.asarray(a), np.asarray(b), rtol=1e-6)
    np.testing.assert_allclose(np.asarray(state.flight.pos_ned),
                               [params.start_x, params.start_y,
                                -params.start_altitude])
    assert int(state.step) == 0


def test_auto_reset_after_termination(step):
    """The glide sinks below h = 20 m within the step: terminated (not
    truncated), the reward is the step's, and obs / state are the start's while
    final_observation keeps the observation reached before the reset."""
    params = EnvParams()
    state = _glide(20.1)
    obs, new, reward, terminated, truncated, info = step(KEY, state,
                                                         _trim_action(params),
                                                         params)
    assert bool(terminated) and not bool(truncated)
    assert bool(info["terminated"]) and not bool(info["truncated"])
    assert float(info["altitude"]) < params.min_altitude
    # In still air the trimmed glide trades ~0.37 m of height a second for drag.
    assert -5.0 < float(reward) < 0.0
    _assert_is_the_start(params, obs, new)
    final = np.asarray(info["final_observation"])
    assert np.all(np.isfinite(final))
    assert np.max(np.abs(final - np.asarray(obs))) > 0.1


def test_non_finite_reward_is_zeroed_and_terminates(step):
    """An altitude of 1e38 m overflows g h in float32, so the reward is inf - inf
    while every cue stays finite: the step reports reward 0, terminated, and
    resets the glider to the start."""
    params = EnvParams()
    state = _glide(1e38)
    cues = np.asarray(ENV.cues(params, state))
    assert np.all(np.isfinite(cues))  # only the reward sees the overflow
    obs, new, reward, terminated, truncated, _ = step(KEY, state,
                                                      _trim_action(params), params)
    assert float(reward) == 0.0
    assert bool(terminated) and not bool(truncated)
    _assert_is_the_start(params, obs, new)


def _stack(members):
    return jax.tree.map(lambda *xs: np.stack([np.asarray(x) for x in xs]),
                        *members)


BAD_MEMBERS = {
    "pitch_limit": (dict(pitch_limit=12.0 * DEG), "EnvParams.pitch_limit",
                    f"{12.0 * DEG:g}"),
    "cue_mask": (dict(cue_mask=np.r_[np.ones(11), 0.5]), "EnvParams.cue_mask",
                 "0.5"),
    "airframe": (dict(airframe=Airframe(mass=0.0)), "Airframe.mass", "= 0 "),
    "updraft": (dict(updraft=GaussianUpdraft(spread=-100.0)),
                "GaussianUpdraft.spread", "-100"),
    "start_altitude": (dict(start_altitude=15.0), "EnvParams.start_altitude",
                       "15"),
}


@pytest.mark.parametrize("case", list(BAD_MEMBERS))
def test_batch_with_one_bad_member_is_refused(case):
    """Four EnvParams stacked along a leading axis, member 2 bad: validate and
    reset refuse the batch (nothing compiled), naming the field and the value."""
    kwargs, field, value = BAD_MEMBERS[case]
    members = [EnvParams(start_x=x) for x in (-50.0, 0.0, 50.0, 25.0)]
    good = _stack(members)
    assert good.validate() is good  # control: the same batch without the bad one
    members[2] = EnvParams(start_x=50.0, **kwargs)
    batch = _stack(members)
    for attempt in (batch.validate, lambda: ENV.reset(KEY, batch)):
        with CompileCounter() as counter, pytest.raises(ValueError) as err:
            attempt()
        assert field in str(err.value) and value in str(err.value), str(err.value)
        assert counter.count == 0


@pytest.mark.parametrize("value", [0.5, 2.0, -1.0, 0.999, np.nan])
def test_cue_mask_must_be_zero_or_one(value):
    """A fractional mask would blend the cue with its fixed value: refused with a
    message naming the field, the value and the allowed values 0 and 1."""
    mask = np.ones(12)
    mask[4] = value
    for attempt in (lambda: EnvParams(cue_mask=mask).validate(),
                    lambda: glider_jax.make_env_params(cue_mask=mask),
                    lambda: ENV.reset(KEY, EnvParams(cue_mask=mask))):
        with CompileCounter() as counter, pytest.raises(ValueError) as err:
            attempt()
        msg = str(err.value)
        assert "EnvParams.cue_mask" in msg and f"{value:g}" in msg, msg
        assert "allowed" in msg and "0" in msg and "1" in msg, msg
        assert counter.count == 0


def test_zero_one_and_boolean_masks_are_accepted():
    for mask in (np.zeros(12), np.ones(12), np.arange(12) % 2 == 0,
                 glider_jax.cue_mask_from_names(["tau", "V_w"])):
        EnvParams(cue_mask=mask).validate()


N_FLY = 8


def test_masking_changes_only_the_observation(step):
    """Three masks (all live, two cues live, none live) with different fixed
    values, the same 8 actions: bitwise the same states and rewards; each
    observation shows the live cue where the mask is 1, the fixed value where 0.
    (The module's jitted step, so nothing new is compiled.)"""
    masks = [np.ones(12), glider_jax.cue_mask_from_names(["tau", "V_w"]),
             np.zeros(12)]
    fixed = [np.zeros(12), np.arange(12.0) - 3.0, np.full(12, 7.5)]
    t = np.arange(N_FLY)
    actions = np.stack([0.5 * np.sin(0.7 * t), 0.9 * np.cos(0.4 * t)], axis=1)
    flights = []
    for m, f in zip(masks, fixed, strict=True):
        params = EnvParams(cue_mask=m, cue_fixed=f)
        obs, state = ENV.reset(KEY, params)
        seen, rewards, states = [np.asarray(obs)], [], []
        for a in actions:
            obs, state, reward, terminated, truncated, _ = step(
                KEY, state, jnp.asarray(a, jnp.float32), params)
            assert not bool(terminated | truncated)
            seen.append(np.asarray(obs))
            rewards.append(float(reward))
            states.append(jax.tree.map(np.asarray, state))
        flights.append((np.stack(seen), np.array(rewards), states))
    live, rewards0, states0 = flights[0]
    for i in (1, 2):
        got, rewards, states = flights[i]
        np.testing.assert_array_equal(rewards, rewards0)
        for a, b in zip(jax.tree.leaves(states), jax.tree.leaves(states0),
                        strict=True):
            np.testing.assert_array_equal(a, b)
        on = masks[i] == 1
        np.testing.assert_array_equal(got[:, on], live[:, on])
        np.testing.assert_array_equal(got[:, ~on],
                                      np.broadcast_to(np.float32(fixed[i][~on]),
                                                      got[:, ~on].shape))
    assert np.ptp(rewards0) > 0.1  # the flight is not trivial
