"""B2 refined in receding windows: where a whole rough flight's gradient is poor.

Through 100 s of turbulent air the gradient of R with respect to the early
setpoints is chaotic, so B2's Adam on the whole sequence stalls well short of
what a pilot with foreknowledge of the gusts could fly. This refines a given
sequence (B2's best, warm-started from the flown flights) a window at a time,
in the manner of receding-horizon control:

- a window of ``steps`` setpoint pairs starting at t0 is optimised by Adam on the
  surrogate return (pilots.optimum.soft_return, its survival sigmoids at
  ``kappa``) of the window and the ``lookahead`` steps after it, flown from the
  state the current sequence reaches at t0; the rest of the sequence is held;
- its last and its best iterate (by the surrogate's hard return over that
  stretch) are scored exactly over the whole episode (pilots.optimum.rollout);
  the better replaces the sequence only if it raises the exact R;
- t0 moves on by ``stride`` steps, from 0 to the end of the episode.

So the result is never worse than the sequence given, and it is still an
open-loop bound with foreknowledge of the air. Pure in (params, actions):
``refine_starts`` vmaps it over a batch of starts.
"""

from __future__ import annotations

import dataclasses
from functools import partial

import jax
import jax.numpy as jnp
import numpy as np
import optax

from glider_jax.env_params import EnvParams
from glider_jax.sharding import dividing_mesh, shard_batch, stack_trees
from pilots.optimum import (
    OptimiseSettings,
    hard_return,
    rollout,
    soft_return,
    surrogate_start,
    surrogate_step,
    to_free,
)


@dataclasses.dataclass(frozen=True)
class WindowSettings:
    """Static settings of the refinement (hashable: a jit static argument).

    steps: setpoint pairs per window (1 s each); stride: steps t0 moves between
    windows; lookahead: steps after the window that its objective flies too;
    iterations: Adam steps per window, at step size lr; kappa: the survival
    sigmoids' scale multiplier (pilots.optimum.OptimiseSettings' kappa_end).
    """

    steps: int = 10
    stride: int = 5
    lookahead: int = 20
    iterations: int = 20
    lr: float = 0.02
    kappa: float = 0.05

    def validate(self) -> WindowSettings:
        for name in ("steps", "stride", "iterations"):
            if getattr(self, name) < 1:
                raise ValueError(f"WindowSettings.{name} = {getattr(self, name)!r} "
                                 "is invalid; allowed: integers >= 1")
        if self.lookahead < 0:
            raise ValueError(f"WindowSettings.lookahead = {self.lookahead!r} is "
                             "invalid; allowed: integers >= 0")
        if not self.lr > 0.0 or not self.kappa > 0.0:
            raise ValueError(f"WindowSettings.lr = {self.lr!r}, kappa = "
                             f"{self.kappa!r}; allowed: numbers > 0")
        return self


def _carries(params: EnvParams, actions: jax.Array):
    """The surrogate's carry before each step of actions (T, 2), at the env's own
    physics step (stacked over T)."""
    start = surrogate_start(params)

    def body(carry, action):
        step = surrogate_step(params, params.substeps, start[0], carry, action)
        return step[0], carry

    return jax.lax.scan(body, start, actions)[1]


def _window_candidates(params: EnvParams, ws: WindowSettings, actions, carries, t0):
    """Two candidate sequences (2, T, 2): ``actions`` with the window at t0
    replaced by its last and its best Adam iterate."""
    n = ws.steps + ws.lookahead
    padded = jnp.concatenate([actions, jnp.zeros((n, 2), actions.dtype)])
    stretch = jax.lax.dynamic_slice(padded, (t0, 0), (n, 2))
    live = t0 + jnp.arange(n) < actions.shape[0]
    carry0 = jax.tree.map(lambda x: x[t0], carries)
    safe = surrogate_start(params)[0]
    kappa_settings = OptimiseSettings()

    def returns(z):
        flown = stretch.at[:ws.steps].set(jnp.tanh(z))
        outs = jax.lax.scan(partial(surrogate_step, params, params.substeps,
                                    safe), carry0, flown)[1]
        reward = jnp.where(live, outs[0], 0.0)
        return (soft_return(params, kappa_settings, ws.kappa, *outs, live=live),
                hard_return(params, reward, *outs[1:]))

    def loss(z):
        soft, hard = returns(z)
        return -soft, hard

    opt = optax.adam(ws.lr)

    def body(carry, _):
        z, state, best_z, best_r = carry
        (_, hard), grad = jax.value_and_grad(loss, has_aux=True)(z)
        grad = jnp.where(jnp.all(jnp.isfinite(grad)), grad, 0.0)
        better = hard > best_r
        best_z, best_r = jnp.where(better, z, best_z), jnp.where(better, hard, best_r)
        updates, state = opt.update(grad, state, z)
        return (optax.apply_updates(z, updates), state, best_z, best_r), None

    z0 = to_free(stretch[:ws.steps])
    init = (z0, opt.init(z0), z0, jnp.asarray(-jnp.inf, actions.dtype))
    (z, _, best_z, _), _ = jax.lax.scan(body, init, None, length=ws.iterations)

    def placed(zz):
        window = padded.at[t0 + jnp.arange(ws.steps)].set(jnp.tanh(zz))
        return window[:actions.shape[0]]

    return jnp.stack([placed(z), placed(best_z)])


def refine_in_windows(params: EnvParams, actions: jax.Array,
                      ws: WindowSettings = WindowSettings()):
    """(actions (T, 2), exact R J/kg) refined from ``actions`` (T, 2) in [-1, 1]
    window by window (module docstring); R never below that of ``actions``."""
    actions = jnp.clip(jnp.asarray(actions), -1.0, 1.0)
    r0 = rollout(params, actions)[0]
    r0 = jnp.where(jnp.isfinite(r0), r0, -jnp.inf)  # a non-finite flight: any beats it
    starts = jnp.arange(0, actions.shape[0], ws.stride)

    def body(carry, t0):
        current, r = carry
        candidates = _window_candidates(params, ws, current, _carries(params,
                                                                      current), t0)
        cand_r = jax.vmap(lambda a: rollout(params, a)[0])(candidates)
        cand_r = jnp.where(jnp.isfinite(cand_r), cand_r, -jnp.inf)
        best = jnp.argmax(cand_r)
        keep = cand_r[best] > r
        return (jnp.where(keep, candidates[best], current),
                jnp.where(keep, cand_r[best], r)), None

    (actions, r), _ = jax.lax.scan(body, (actions, r0), starts)
    return actions, r


@partial(jax.jit, static_argnames="ws")
def _refine_many_jit(params, actions, ws):
    return jax.vmap(refine_in_windows, in_axes=(0, 0, None))(params, actions, ws)


def refine_starts(params_list, actions, ws: WindowSettings = WindowSettings()):
    """refine_in_windows for several starts (a list of EnvParams, actions (n, T,
    2)) in one compiled call, sharded over the devices as B2's starts are:
    (actions (n, T, 2), R (n,) J/kg)."""
    ws = ws.validate()
    n = len(params_list)
    if np.shape(actions)[:1] != (n,):
        raise ValueError(f"actions has shape {np.shape(actions)}: allowed: ({n}, T, "
                         "2), one sequence per start")
    stacked = stack_trees([p.validate() for p in params_list])
    mesh = dividing_mesh(n)
    stacked, actions = shard_batch((stacked, jnp.asarray(actions)), mesh)
    return _refine_many_jit(stacked, actions, ws)
