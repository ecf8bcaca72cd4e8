"""The classical thermalling pilot (docs/study.md, B3): variometer, EKF, flights."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from glider_jax import GaussianUpdraft, SoaringEnv, UniformWind
from glider_jax.airframe import Airframe
from glider_jax.env_params import make_env_params
from glider_jax.trim import glide_condition
from pilots.thermalling import (
    ThermallingPilot,
    ekf_reset,
    ekf_update,
    fly_pilot,
    polar_sink,
)

#: The eight evaluation starts (paper Fig. 6) (m north, m east), heading +x.
STARTS = ((-50.0, -50.0), (0.0, -70.7), (50.0, -50.0), (70.7, 0.0),
          (50.0, 50.0), (0.0, 70.7), (-50.0, 50.0), (-70.7, 0.0))
#: Floor on R per start, J/kg; straight gliding from the starts gives about -600
#: and the pilot 3.5-5.3 kJ/kg (mean 4.34 kJ/kg) in the reference run.
R_FLOOR = 3000.0

ENV = SoaringEnv()


def _fly_batch(pilot, params_list):
    params = jax.tree.map(lambda *a: jnp.stack([jnp.asarray(v) for v in a]),
                          *params_list)
    fly = jax.jit(jax.vmap(fly_pilot, in_axes=(None, None, 0, None)),
                  static_argnums=1)
    return fly(pilot, ENV, params, jax.random.PRNGKey(0))


def test_polar_sink_matches_the_trimmed_glide():
    af = Airframe()
    for v in (8.0, 10.0, 14.0):
        gamma = glide_condition(af, jnp.asarray(v))[2]
        trim_sink = -v * float(jnp.sin(gamma))
        np.testing.assert_allclose(float(polar_sink(af, v, 0.0)), trim_sink,
                                   rtol=2e-3)
    # at 8 m/s (above the min-drag CL) a bank raises the sink via the load factor
    assert float(polar_sink(af, 8.0, 0.6)) > float(polar_sink(af, 8.0, 0.0)) + 0.005


def test_ekf_converges_on_a_synthetic_thermal():
    """Circles of 20 m drifting onto a 3 m/s, R = 60 m thermal, 0.1 m/s noise.

    (Circles about one fixed point cannot separate W, R and the offset along
    the line to the centre: the readings on a circle depend on two of them.)
    """
    pilot = ThermallingPilot()
    w_true, r_true, centre = 3.0, 60.0, np.array([20.0, -15.0])
    n = 240
    angles = np.linspace(0.0, 12 * np.pi, n)
    frac = np.linspace(0.0, 1.0, n)[:, None]
    path = np.array([-30.0, 10.0]) * (1.0 - frac) + centre * frac
    track = path + 20.0 * np.stack([np.cos(angles), np.sin(angles)], axis=1)
    z = w_true * np.exp(-np.sum((track - centre) ** 2, axis=1) / r_true**2)
    z = z + 0.1 * np.asarray(jax.random.normal(jax.random.PRNGKey(1), z.shape))
    x, p = ekf_reset(pilot, jnp.asarray(z[0]),
                     jnp.array([track[0, 0], track[0, 1], -100.0]),
                     jnp.asarray(np.pi / 2))

    def body(carry, inp):
        x, p = carry
        return ekf_update(pilot, x, p, inp[0], inp[1], 1.0), None

    (x, p), _ = jax.lax.scan(body, (x, p), (jnp.asarray(z), jnp.asarray(track)))
    x = np.asarray(x)
    assert np.linalg.norm(x[2:] - centre) < 5.0, x
    assert abs(x[0] - w_true) < 0.3, x
    assert abs(x[1] - r_true) < 15.0, x
    assert np.all(np.isfinite(np.asarray(p)))


def test_pilot_reads_only_the_air_at_the_glider():
    """Structural: the act of a pilot is unchanged when the updraft field is
    replaced by a uniform wind equal to the air at the glider (the pitot's
    view), so it cannot use the field's strength or centre."""
    params = make_env_params()
    pilot = ThermallingPilot()
    act = jax.jit(lambda ps, s, prm: pilot.act(ps, s, prm, None))
    step = jax.jit(lambda s, a: ENV.step_env(None, s, a, params)[1])
    _, state = ENV.reset(jax.random.PRNGKey(0), params)
    ps = pilot.init(state, params)
    for _ in range(4):
        action, ps_next = act(ps, state, params)
        wind = params.updraft.wind_ned(state.flight.pos_ned, 0.0)
        local = params.replace(updraft=UniformWind(
            north=wind[0], east=wind[1], down=wind[2]))
        action_local, ps_local = act(ps, state, local)
        np.testing.assert_array_equal(np.asarray(action), np.asarray(action_local))
        np.testing.assert_array_equal(np.asarray(ps_next.ekf_x),
                                      np.asarray(ps_local.ekf_x))
        state, ps = step(state, action), ps_next


def test_behaviour_follows_the_air():
    """A moved thermal is found from 70.7 m; in still air the pilot glides
    straight and never starts thermalling."""
    pilot = ThermallingPilot()
    moved = make_env_params(updraft=GaussianUpdraft(x_c=40.0, y_c=30.0),
                            start_x=-10.0, start_y=-20.0)
    still = make_env_params(updraft=GaussianUpdraft(w0=0.0), start_x=-50.0,
                            start_y=-50.0)
    ret, traj = _fly_batch(pilot, [moved, still])
    ret = np.asarray(ret)
    assert ret[0] > R_FLOOR, ret
    est = np.asarray(traj["ekf_x"][0, -1])
    assert np.linalg.norm(est[2:] - np.array([40.0, 30.0])) < 25.0, est
    assert ret[1] < 0.0, ret
    assert not np.any(np.asarray(traj["thermalling"][1]))
    assert np.allclose(np.asarray(traj["action"][1, :, 1]), 0.0)


def test_gains_energy_from_the_eight_starts():
    pilot = ThermallingPilot()
    ret, traj = _fly_batch(pilot, [make_env_params(start_x=x, start_y=y)
                                   for x, y in STARTS])
    ret = np.asarray(ret)
    print("R per start (J/kg):", np.round(ret), "mean", ret.mean())
    assert np.all(np.asarray(traj["valid"])), "an episode terminated early"
    assert np.all(ret > R_FLOOR), ret
    assert ret.mean() > 4000.0, ret


@pytest.mark.slow
def test_vmaps_over_pilot_parameters():
    pilots = jax.tree.map(lambda a: jnp.stack([jnp.asarray(a)] * 2),
                          ThermallingPilot())
    pilots = pilots.replace(thermal_bank=jnp.array([0.5, 0.6]))
    params = make_env_params()
    fly = jax.jit(jax.vmap(fly_pilot, in_axes=(0, None, None, None)),
                  static_argnums=1)
    ret, _ = fly(pilots, ENV, params, jax.random.PRNGKey(0))
    assert ret.shape == (2,) and np.all(np.isfinite(np.asarray(ret)))
