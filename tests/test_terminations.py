"""Break conditions (paper section 2.3.3, eq. 3) and finiteness at the bounds.

Terminated: h < 20 m, V < 6 m/s, V > 30 m/s, alpha > 14 deg; truncated at step
100; never both. The thresholds are checked on both sides, on is_terminal and
through real steps; states at and inside the bounds, stepped with extreme
actions, give finite observations and rewards.
"""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import glider_jax
from glider_jax import EnvParams, SoaringEnv
from glider_jax.env import EnvState
from glider_jax.state import FlightState

DEG = math.pi / 180.0
KEY = jax.random.PRNGKey(0)
ENV = SoaringEnv()


@pytest.fixture(scope="module")
def step_env():
    """jit(step_env) shared by the module (float32, one glider)."""
    return jax.jit(ENV.step_env)


@pytest.fixture(scope="module")
def batched_step():
    """jit(vmap(step_env)) over states and actions (float32, N_BATCH gliders)."""
    return jax.jit(jax.vmap(ENV.step_env, in_axes=(None, 0, 0, None)))


def make_state(*, altitude=100.0, airspeed=10.0, alpha=0.0, roll=0.0, pitch=None,
               step=0, rates=(0.0, 0.0, 0.0), x=300.0, y=300.0) -> EnvState:
    """A state with the given air data, far from the updraft (still air there).

    The pitch defaults to alpha (a level flight path), beta = 0.
    """
    pitch = alpha if pitch is None else pitch
    f32 = jnp.float32
    flight = FlightState(
        pos_ned=jnp.array([x, y, -altitude], f32),
        vel_body=jnp.array([airspeed * math.cos(alpha), 0.0,
                            airspeed * math.sin(alpha)], f32),
        euler=jnp.array([roll, pitch, 0.0], f32),
        rates=jnp.array(rates, f32),
    )
    return EnvState(flight=flight, integral=jnp.zeros(2, f32),
                    step=jnp.asarray(step, jnp.int32))


def cues_of(state: EnvState, params: EnvParams) -> jax.Array:
    return ENV.cues(params, state)


@pytest.mark.parametrize(
    ("field", "inside", "outside"),
    [
        ("altitude", 20.01, 19.99),
        ("airspeed", 6.01, 5.99),
        ("airspeed", 29.99, 30.01),
        ("alpha", 13.99 * DEG, 14.01 * DEG),
    ],
    ids=["h<20", "V<6", "V>30", "alpha>14"],
)
def test_is_terminal_at_each_bound(field, inside, outside):
    """is_terminal flips exactly at the paper's thresholds."""
    params = EnvParams()
    for value, expected in ((inside, False), (outside, True)):
        state = make_state(**{field: value})
        cues = cues_of(state, params)
        got = bool(SoaringEnv.is_terminal(params, cues, state.flight))
        assert got is expected, (field, value)


def test_is_terminal_on_nonfinite_state():
    params = EnvParams()
    state = make_state()
    bad = state.flight.replace(vel_body=state.flight.vel_body.at[0].set(jnp.nan))
    cues = ENV.cues(params, state.replace(flight=bad))
    assert bool(SoaringEnv.is_terminal(params, cues, bad))


def test_steady_flight_is_not_terminated(step_env):
    """The trimmed 10 m/s glide, far from every bound, runs on."""
    params = EnvParams()
    state = _trimmed(10.0)
    _, _, _, terminated, truncated, _ = step_env(KEY, state, _trim_action(params),
                                                 params)
    assert not bool(terminated) and not bool(truncated)


def _trimmed(airspeed, altitude=100.0, step=0) -> EnvState:
    """The still-air trim at ``airspeed``, placed far from the updraft."""
    flight, _ = glider_jax.trim_glide(airspeed)
    flight = jax.tree.map(lambda a: a.astype(jnp.float32), flight)
    flight = flight.replace(pos_ned=jnp.array([300.0, 300.0, -altitude],
                                              jnp.float32))
    return EnvState(flight=flight, integral=jnp.zeros(2, jnp.float32),
                    step=jnp.asarray(step, jnp.int32))


def _trim_action(params) -> jax.Array:
    """The action that holds the 10 m/s trim pitch, wings level."""
    theta = float(glider_jax.trim_glide(10.0)[0].euler[1])
    return jnp.array([theta / params.pitch_limit, 0.0], jnp.float32)


@pytest.mark.parametrize(
    ("overrides", "name"),
    [
        ({"min_altitude": 99.9}, "altitude"),  # the glide sinks 0.37 m in 1 s
        ({"min_airspeed": 10.2, "start_airspeed": 10.5}, "min airspeed"),
        ({"max_airspeed": 9.8}, "max airspeed"),
        ({"max_alpha": 7.0 * DEG}, "alpha"),  # the trim flies alpha 7.64 deg
    ],
)
def test_a_step_ending_beyond_a_bound_terminates(step_env, overrides, name):
    """Through step_env: the glide at 10 m/s, 100 m, alpha 7.64 deg ends an
    episode whose bound it crosses; the truncation flag stays off."""
    params = EnvParams(**overrides).validate()
    state = _trimmed(10.0)
    _, _, reward, terminated, truncated, _ = step_env(KEY, state,
                                                      _trim_action(params), params)
    assert bool(terminated), name
    assert not bool(truncated), name
    assert np.isfinite(float(reward))


def test_truncation_at_100_steps(step_env):
    params = EnvParams()
    for step, expected in ((98, False), (99, True)):
        state = _trimmed(10.0, step=step)
        _, new, _, terminated, truncated, _ = step_env(
            KEY, state, _trim_action(params), params)
        assert bool(truncated) is expected
        assert not bool(terminated)
        assert int(new.step) == step + 1


def test_terminated_and_truncated_never_both(step_env):
    """At the last step and crossing a bound: terminated only."""
    params = EnvParams()
    state = _trimmed(10.0, altitude=20.1, step=99)
    _, _, _, terminated, truncated, _ = step_env(KEY, state, _trim_action(params),
                                                 params)
    assert bool(terminated) and not bool(truncated)


#: States at the bounds and at the corners of the envelope.
BOUND_STATES = {
    "h=20": {"altitude": 20.0},
    "V=6": {"airspeed": 6.0},
    "V=30": {"airspeed": 30.0},
    "alpha=14": {"alpha": 14.0 * DEG, "airspeed": 7.0},
    "V=6 alpha=14": {"airspeed": 6.0, "alpha": 14.0 * DEG},
    "V=30 alpha=-5": {"airspeed": 30.0, "alpha": -5.0 * DEG},
    "roll=60": {"roll": 60.0 * DEG},
    "roll=-90 pitch=-40": {"roll": -90.0 * DEG, "pitch": -40.0 * DEG},
    "spinning": {"rates": (2.0, -1.0, 1.5)},
    "in the core": {"x": 0.0, "y": 0.0},
    "core flank": {"x": 25.0, "y": -25.0, "roll": 45.0 * DEG},
}
EXTREME_ACTIONS = [(1.0, 1.0), (-1.0, -1.0), (1.0, -1.0), (-1.0, 1.0),
                   (50.0, -50.0), (0.0, 0.0)]
#: One batch size for both finiteness tests, so that they share a compile.
N_BATCH = len(BOUND_STATES) * len(EXTREME_ACTIONS)


def test_no_nan_or_inf_at_or_inside_the_bounds(batched_step):
    """Every bound state with every extreme action: finite obs, reward, state."""
    params = EnvParams()
    batched = batched_step
    states = [make_state(**kw) for kw in BOUND_STATES.values()]
    pairs = [(s, a) for s in states for a in EXTREME_ACTIONS]
    state = jax.tree.map(lambda *xs: jnp.stack(xs), *[s for s, _ in pairs])
    actions = jnp.array([a for _, a in pairs], jnp.float32)
    obs, new, reward, terminated, truncated, info = batched(KEY, state, actions,
                                                            params)
    for name, value in (("obs", obs), ("reward", reward),
                        ("pos", new.flight.pos_ned), ("vel", new.flight.vel_body),
                        ("euler", new.flight.euler), ("rates", new.flight.rates),
                        ("cues", info["cues_si"])):
        assert np.all(np.isfinite(np.asarray(value))), name
    assert not np.any(np.asarray(terminated & truncated))


def test_no_nan_or_inf_from_random_states_inside_the_envelope(batched_step):
    """N_BATCH random states inside the bounds, random actions in [-1.5, 1.5]^2."""
    params = EnvParams()
    rng = np.random.default_rng(7)
    n = N_BATCH
    states = [make_state(altitude=rng.uniform(20.0, 300.0),
                         airspeed=rng.uniform(6.0, 30.0),
                         alpha=rng.uniform(-5.0, 14.0) * DEG,
                         roll=rng.uniform(-60.0, 60.0) * DEG,
                         rates=tuple(rng.uniform(-1.0, 1.0, 3)),
                         x=rng.uniform(-80, 80), y=rng.uniform(-80, 80))
              for _ in range(n)]
    state = jax.tree.map(lambda *xs: jnp.stack(xs), *states)
    actions = jnp.asarray(rng.uniform(-1.5, 1.5, (n, 2)), jnp.float32)
    obs, new, reward, terminated, truncated, _ = batched_step(KEY, state, actions,
                                                              params)
    assert np.all(np.isfinite(np.asarray(obs)))
    assert np.all(np.isfinite(np.asarray(reward)))
    assert np.all(np.isfinite(np.asarray(new.flight.vel_body)))
    assert not np.any(np.asarray(terminated & truncated))
